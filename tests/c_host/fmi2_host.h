/* The FMI 2.0 co-simulation calls the test hosts make, as the function types they dlsym (the FMI 2.0
 * "default" platform: doubles, int Booleans, unsigned value references). */
#ifndef FMI2_HOST_H
#define FMI2_HOST_H

#include <stddef.h>

typedef void *Component;
typedef void (*Logger)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, int);
    void *env;
} Callbacks;

typedef Component (*Instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
typedef int (*SetupExperiment)(Component, int, double, double, int, double);
typedef int (*ModeChange)(Component);
typedef int (*DoStep)(Component, double, double, int);
typedef void (*FreeInstance)(Component);

#endif
