/* Steps a building's environment (env_step.c) from a bear-fmu data block, for the sanitizer and valgrind tests.
 *
 * usage: drive_env BLOCK STEPS DT OCCUPANTS CLASSIC
 * From every state at 21 degC, STEPS steps of DT s under the synthetic weather of drive.h with activity
 * 120 W/person, the action of zone a at step k 1.5 sin(k + a) (some clipped), ac_map 0 for every third zone,
 * q_scale 1000 W where mapped, target 22 degC, occupant weights a % 2 + 1, an observation of 2 m + 3 entries
 * whose table entry i at step k is k + i / 1000, the occupant block from m + 3; OCCUPANTS and CLASSIC as
 * env_step.h's fields. Prints, each step, the command, q_hvac, error (m each), summary (4) and observation,
 * one number a line (%.17g).
 */
#include <stdio.h>
#include <stdlib.h>

#include "drive.h"
#include "env_step.h"

static void print(const double *a, int count)
{
    for (int i = 0; i < count; i++)
        printf("%.17g\n", a[i]);
}

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: %s BLOCK STEPS DT OCCUPANTS CLASSIC\n", argv[0]);
        return 2;
    }
    double *block;
    bear_model *model = open_block(argv[1], &block);
    if (model == NULL)
        return 2;
    int n = bear_n_states(model), m = bear_n_zones(model), steps = atoi(argv[2]) + 1, width = 2 * m + 3;
    double dt = atof(argv[3]);
    double *zone = malloc(sizeof(double) * 4 * (size_t)m), *out = malloc(sizeof(double) * (5 * (size_t)m + width + 4));
    double *series = malloc(sizeof(double) * 7 * (size_t)steps);
    double *table = malloc(sizeof(double) * (size_t)steps * width);
    double *x = malloc(sizeof(double) * 2 * (size_t)n);
    bear_env env = {model, m, steps, width, m + 3, 0, atoi(argv[5]), atoi(argv[4]), dt,
                    zone, zone + m, zone + 2 * m, zone + 3 * m, series, series + steps, table, {x, x + n},
                    out, out + m, out + 2 * m, out + 3 * m, out + 4 * m, out + 5 * m, out + 5 * m + width};
    for (int a = 0; a < m; a++) {
        zone[a] = a % 3 == 2 ? 0.0 : 1.0;
        zone[m + a] = 1000.0 * zone[a];
        zone[2 * m + a] = 22.0;
        zone[3 * m + a] = a % 2 + 1.0;
    }
    for (int k = 0; k < steps; k++) {
        double *s = series + steps + 6 * k;
        series[k] = k * dt;
        weather(k * dt, s);
        s[5] = 120.0;
        for (int i = 0; i < width; i++)
            table[(size_t)k * width + i] = k + i / 1000.0;
    }
    for (int i = 0; i < n; i++)
        x[i] = 21.0;
    int status = 0;
    for (int k = 0; k + 1 < steps && !status; k++) {
        for (int a = 0; a < m; a++)
            env.action[a] = 1.5 * sin(k + a);
        status = bear_env_step(&env, k, k % 2);
        if (!status) {
            print(env.command, m);
            print(env.q_hvac, m);
            print(env.error, m);
            print(env.summary, 4);
            print(env.obs, width);
        }
    }
    if (!status && bear_env_step(&env, steps - 1, 0) != 2)
        status = 3; /* the last step has no next observation */
    if (status) {
        fprintf(stderr, "status %d: %s\n", status, bear_error(model));
        return 1;
    }
    bear_close(model);
    free(block);
    free(zone);
    free(out);
    free(series);
    free(table);
    free(x);
    return 0;
}
