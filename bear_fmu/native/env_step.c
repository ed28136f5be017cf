/* The building environment's step in C: see env_step.h. The reference is bear_fmu/env/task.py. */
#include "env_step.h"

#include <math.h>
#include <string.h>

#define DISCRETE_LEVELS 200.0 /* task.DISCRETE_LEVELS */

/* BuildingTask._clean and the heat: commands, magnitudes and heat from the action; whether any entry was clipped
 * (-1: an entry is NaN or infinite). */
static int command(bear_env *env)
{
    int clipped = 0;
    for (int a = 0; a < env->m; a++) {
        double v = env->action[a];
        if (env->discrete)
            v = v * (2.0 / DISCRETE_LEVELS) - 1.0;
        double magnitude = fabs(v);
        if (!(magnitude <= 1.0)) {
            if (!isfinite(v))
                return -1;
            clipped = 1;
            v = v < 0.0 ? -1.0 : 1.0;
            magnitude = 1.0;
        }
        v *= env->ac_map[a]; /* exact where the map is 1 */
        env->command[a] = v;
        env->magnitude[a] = magnitude;
        env->q_hvac[a] = v * env->q_scale[a];
    }
    return clipped;
}

/* BuildingTask.observe: the observation of step j, zone temperatures t, its occupants at t_occ. */
static void observe(bear_env *env, int j, const double *t, const double *t_occ)
{
    int m = env->m;
    double *obs = env->obs, *heat = env->obs + env->occupant_offset;
    memcpy(obs, env->table + (size_t)j * env->observation, sizeof(double) * (size_t)env->observation);
    memcpy(obs, t, sizeof(double) * (size_t)m);
    if (env->occupants == BEAR_OCCUPANTS_SCHEDULED) {
        bear_people_heat(env->model, env->times[j], t_occ, heat);
    } else if (env->occupants != BEAR_OCCUPANTS_NONE) {
        double mean = 0.0, activity = env->site[6 * (size_t)j + 5];
        for (int a = 0; a < m; a++)
            mean += t_occ[a] * (1.0 / m);
        double per_person = env->occupants == BEAR_OCCUPANTS_SENSIBLE ? bear_sensible_heat(activity, mean)
                                                                      : bear_sensible_heat_nonlinear(activity, mean);
        for (int a = 0; a < m; a++)
            heat[a] = per_person * env->occupant_weights[a];
    }
}

int bear_env_step(bear_env *env, int k, int from)
{
    if (k < 0 || k + 1 >= env->steps || (from != 0 && from != 1))
        return 2;
    int clipped = command(env);
    if (clipped < 0)
        return 1;
    const double *s = env->site + 6 * (size_t)k, *x = env->states[from];
    double *t = env->states[1 - from];
    if (bear_step(env->model, env->dt, env->times[k], x, s[0], s[1], s[2], s[3], s[4], env->q_hvac, s[5], NULL, 1,
                  1, t))
        return -1;
    double commands = 0.0, errors = 0.0, energy = 0.0;
    for (int a = 0; a < env->m; a++) {
        double e = (t[a] - env->target[a]) * env->ac_map[a];
        env->error[a] = e;
        errors += e * e;
        commands += env->command[a] * env->command[a];
        energy += env->magnitude[a] * env->q_scale[a];
    }
    env->summary[0] = sqrt(commands);
    env->summary[1] = sqrt(errors);
    env->summary[2] = env->dt * energy;
    env->summary[3] = clipped;
    if (env->classic)
        observe(env, k, t, x);
    else
        observe(env, k + 1, t, t);
    return 0;
}
