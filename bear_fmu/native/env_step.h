/* The building environment's step in C: an agent's action to HVAC heat, the building step (bear_step.h), the
 * step's comfort error and norms and the next observation, in one call.
 *
 * It mirrors bear_fmu/env/task.py (BuildingTask.command, outcome and observe), which stays the readable
 * reference; tests/test_env.py holds the two together. The reward itself stays in Python (any callable).
 * Not part of the FMU: the FMI layer steps the building alone.
 */
#ifndef BEAR_ENV_STEP_H
#define BEAR_ENV_STEP_H

#include "bear_step.h"

#ifdef __cplusplus
extern "C" {
#endif

/* How an observation's occupant block is filled (BuildingTask.observe). */
enum bear_occupants {
    BEAR_OCCUPANTS_NONE = 0,      /* the table's zeros stand */
    BEAR_OCCUPANTS_SCHEDULED = 1, /* the envelope's scheduled people at each zone's air (bear_people_heat) */
    BEAR_OCCUPANTS_SENSIBLE = 2,  /* bear_sensible_heat at the zones' mean air, times occupant_weights */
    BEAR_OCCUPANTS_NONLINEAR = 3  /* bear_sensible_heat_nonlinear there (BEAR's observation), times the weights */
};

/* An environment: sizes, flags and the caller's arrays, which must stay valid while it steps. */
typedef struct bear_env {
    bear_model *model;
    int m;               /* zones */
    int steps;           /* length of the series (times, site, table) */
    int observation;     /* length of an observation */
    int occupant_offset; /* index of the first zone's occupant heat in an observation */
    int discrete;        /* actions are levels: command = level * 2 / 200 - 1 */
    int classic;         /* BEAR's lag: the observation of the step taken, its occupants at the state before */
    int occupants;       /* enum bear_occupants */
    double dt;           /* s */
    const double *ac_map, *q_scale, *target, *occupant_weights; /* m each: 0 or 1, W per unit command, degC, - */
    const double *times; /* steps: s since 1 January 00:00 */
    const double *site;  /* steps x 6: T_out, T_ground (degC), ghi, dni, dhi (W/m2), activity (W/person) */
    const double *table; /* steps x observation: each step's observation without its zone and occupant blocks */
    double *states[2];   /* n each: a step goes from one to the other */
    double *action;      /* m, in: the action (levels where discrete) */
    double *command;     /* m, out: the command in [-1, 1], clipped, times ac_map */
    double *magnitude;   /* m, out: |command| before ac_map, clipped to 1 */
    double *q_hvac;      /* m, out: command * q_scale, W */
    double *error;       /* m, out: ac_map (T - target), K */
    double *obs;         /* observation, out: of step k + 1 (classic: k) */
    double *summary;     /* 4, out: ||command||_2, ||error||_2 (K), energy sum |q| dt (J), clipped (1) or not (0) */
} bear_env;

/* Step k of the series from states[from] into states[1 - from]: 0; 1 where the action has a NaN or infinite entry
 * (nothing stepped); 2 where k or from is out of range; -1 where the building step failed (bear_error). */
int bear_env_step(bear_env *env, int k, int from);

#ifdef __cplusplus
}
#endif

#endif
