/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include "sr_log.h"

void sr_log_init(SR_Log *log, const SR_Logger *logger, const char *instance_name, int debug_on)
{
    memset(log, 0, sizeof(*log));
    if (logger) log->logger = *logger;
    log->instance_name = instance_name ? instance_name : "";
    log->function = "";
    log->debug_on = debug_on;
    for (int c = 0; c < SR_LOG_CATEGORY_COUNT; c++) log->category_on[c] = 1;
}

static void emit(const SR_Log *log, SR_Status status, SR_LogCategory category, const char *fmt,
                 va_list args)
{
    if (!log->logger.callback || !log->logger.forward) return;
    const int always = status >= SR_STATUS_ERROR;
    if (!always && !(log->debug_on && log->category_on[category])) return;
    char message[1024];
    const int n = snprintf(message, sizeof(message), "%s: ", log->function);
    if (n >= 0 && (size_t)n < sizeof(message)) vsnprintf(message + n, sizeof(message) - (size_t)n, fmt, args);
    log->logger.forward(&log->logger, log->instance_name, status, SR_LOG_CATEGORY_NAMES[category], message);
}

SR_Status sr_report(const SR_Log *log, SR_Status status, const char *fmt, ...)
{
    const SR_LogCategory category = status == SR_STATUS_WARNING ? SR_LOG_logStatusWarning :
                                    status == SR_STATUS_DISCARD ? SR_LOG_logStatusDiscard :
                                    SR_LOG_logStatusError;
    va_list args;
    va_start(args, fmt);
    emit(log, status, category, fmt, args);
    va_end(args);
    return status;
}

void sr_debug(const SR_Log *log, SR_LogCategory category, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    emit(log, SR_STATUS_OK, category, fmt, args);
    va_end(args);
}

/* The category called name, or -1. */
static int category_of(const char *name)
{
    for (int c = 0; name && c < SR_LOG_CATEGORY_COUNT; c++) {
        if (strcmp(name, SR_LOG_CATEGORY_NAMES[c]) == 0) return c;
    }
    return -1;
}

SR_Status sr_log_set_categories(SR_Log *log, int on, size_t n, const char *const categories[])
{
    if (n > 0 && !categories) return sr_error(log, "categories is NULL but nCategories = %zu", n);
    for (size_t i = 0; i < n; i++) {
        if (category_of(categories[i]) >= 0) continue;
        char known[256] = "";
        for (int c = 0; c < SR_LOG_CATEGORY_COUNT; c++) {
            if (c > 0) strncat(known, ", ", sizeof(known) - strlen(known) - 1);
            strncat(known, SR_LOG_CATEGORY_NAMES[c], sizeof(known) - strlen(known) - 1);
        }
        return sr_error(log, "unknown log category \"%s\"; expected one of %s",
                        categories[i] ? categories[i] : "(null)", known);
    }
    /* FMI 2.0 and 3.0, SetDebugLogging: on with categories: only these are
       output; off with categories: these are no longer output, the others
       stay as they were; no categories: all of them. */
    if (on && n > 0) {
        log->debug_on = 1;
        for (int c = 0; c < SR_LOG_CATEGORY_COUNT; c++) log->category_on[c] = 0;
    } else if (n == 0) {
        log->debug_on = on;
        for (int c = 0; c < SR_LOG_CATEGORY_COUNT; c++) log->category_on[c] = 1;
    }
    for (size_t i = 0; i < n; i++) log->category_on[category_of(categories[i])] = on;
    return SR_STATUS_OK;
}
