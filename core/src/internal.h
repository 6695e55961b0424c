/*
 * Internal declarations shared by the cstsim core files.  Nothing here is part
 * of the public API (cstsim.h).
 *
 *   cst_components.h  the physical components (gearbox, clutch, HTC, thermal,
 *                     control, motor, load, signals)
 *   cst_solver.h      the generic Rosenbrock integrator
 *   cst_model.h       the model assembled from them
 */
#ifndef CST_INTERNAL_H
#define CST_INTERNAL_H

#include "cst_components.h"
#include "cst_model.h"
#include "cst_solver.h"

#endif
