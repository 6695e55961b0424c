/*
 * Messages: the model's last error (cst_last_error) and the list of problems
 * that validation collects, one line "dotted.name<TAB>reason" per problem.
 */
#include "internal.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

int set_error(cst_model *m, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m->err, sizeof m->err, fmt, ap);
    va_end(ap);
    return code;
}

/* advance pr->used by what a snprintf-like call reported, within the buffer */
static void used_more(problems *pr, int k)
{
    if (k > 0)
        pr->used = pr->used + k < pr->size ? pr->used + k : pr->size - 1;
}

void problem(problems *pr, const char *key, const char *fmt, ...)
{
    pr->count++;
    if (!pr->buf || pr->used >= pr->size - 1)
        return;
    used_more(pr, snprintf(pr->buf + pr->used, (size_t)(pr->size - pr->used), "%s\t", key));
    va_list ap;
    va_start(ap, fmt);
    used_more(pr, vsnprintf(pr->buf + pr->used, (size_t)(pr->size - pr->used), fmt, ap));
    va_end(ap);
    if (pr->used < pr->size - 1)
        pr->buf[pr->used++] = '\n';
    pr->buf[pr->used] = '\0';
}

problems problems_start(char *buf, int size)
{
    problems pr = {buf, size, 0, 0};
    if (buf && size > 0)
        buf[0] = '\0';
    return pr;
}

const char *first_problem(char *report)
{
    char *nl = strchr(report, '\n'), *tab = strchr(report, '\t');
    if (nl)
        *nl = '\0';
    if (tab)
        *tab = ' ';
    return report;
}
