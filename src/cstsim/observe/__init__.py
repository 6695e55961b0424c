"""The online observer: clutch heat and separator temperature of running CSTs, live.

``cstsim observe CONFIG.toml`` runs it as a service (docs/observer.md). Its parts:

* :mod:`.estimator`: the C model of the replay (:mod:`cstsim.analysis.replay`), stepped
  on each sample as it arrives, with the replay's engagement detection and idle bias,
  the heat and peak of the current start, and a forecast run ahead from a copy of the
  model's state;
* :mod:`.frames`: samples of single signals, as a PLC link delivers them, assembled
  into frames of one time each: Bad values dropped, late and out-of-order samples
  counted, stale and frozen signals reported;
* :mod:`.config`: the service's TOML file, checked whole.
"""
