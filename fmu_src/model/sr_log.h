/* Logging through the importer's logger. The categories are the variable
   table's (generated sr_variables.h), so C cannot log under a name that
   modelDescription.xml does not declare. Every message starts with the FMI
   function being executed; Error and Fatal are always reported, the rest
   only as SetDebugLogging allows. No FMI types here: a layer hands over its
   logger as an SR_Logger. */
#ifndef SR_LOG_H
#define SR_LOG_H

#include <stddef.h>
#include "sr_variables.h"

/* The values of fmi2Status and fmi3Status from OK to Fatal, so that a layer
   translates a status with a cast. */
typedef enum { SR_STATUS_OK = 0, SR_STATUS_WARNING, SR_STATUS_DISCARD, SR_STATUS_ERROR,
               SR_STATUS_FATAL } SR_Status;

/* Any function pointer: C99 converts function pointers to one another and
   back without loss, so the logger's real type survives in here. */
typedef void (*SR_AnyFunction)(void);

/* The importer's logger as a layer received it: forward knows its real type
   (fmi2CallbackLogger, fmi3LogMessageCallback), casts callback back to it and
   calls it with the version's arguments. */
typedef struct SR_Logger {
    void (*forward)(const struct SR_Logger *logger, const char *instance_name, SR_Status status,
                    const char *category, const char *message);
    SR_AnyFunction callback;    /* NULL: the importer gave no logger */
    void *environment;          /* the importer's, passed back to it */
} SR_Logger;

typedef struct {
    SR_Logger logger;
    const char *instance_name;  /* owned by the instance */
    const char *function;       /* the FMI function being executed (its __func__) */
    int debug_on;               /* loggingOn: whether anything below Error is sent */
    int category_on[SR_LOG_CATEGORY_COUNT];
} SR_Log;

#if defined(__MINGW32__)
/* MinGW's printf checking is msvcrt's, which knows no %zu; the messages go through the
   C99 printf that __USE_MINGW_ANSI_STDIO selects, which gnu_printf describes */
#define SR_PRINTF(fmt, args) __attribute__((format(gnu_printf, fmt, args)))
#elif defined(__GNUC__)
#define SR_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define SR_PRINTF(fmt, args)
#endif

void sr_log_init(SR_Log *log, const SR_Logger *logger, const char *instance_name, int debug_on);

/* "function: message" with a status above OK, under the category of that
   status (logStatusError, ...); returns status, so that a rejection is one
   `return sr_error(...)`. */
SR_Status sr_report(const SR_Log *log, SR_Status status, const char *fmt, ...) SR_PRINTF(3, 4);
#define sr_error(log, ...) sr_report((log), SR_STATUS_ERROR, __VA_ARGS__)
#define sr_discard(log, ...) sr_report((log), SR_STATUS_DISCARD, __VA_ARGS__)

/* "function: message" with status OK under category, if enabled. */
void sr_debug(const SR_Log *log, SR_LogCategory category, const char *fmt, ...) SR_PRINTF(3, 4);

/* SetDebugLogging as FMI 2.0 and 3.0 define it; an unknown category is an
   Error and changes nothing. */
SR_Status sr_log_set_categories(SR_Log *log, int on, size_t n, const char *const categories[]);

#endif
