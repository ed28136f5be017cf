/* Steps a building from a bear-fmu data block with the C step alone, for the sanitizer and valgrind tests.
 *
 * usage: drive_step BLOCK STEPS DT NEW_DT
 * From every state at 21 degC it takes STEPS steps of DT s under a synthetic weather (the same formula as
 * tests/test_cstep.py's), then one batch step of two copies and one single step of NEW_DT s (a size the block
 * need not hold), and prints the states, one number a line (%.17g); then the ideal controller's heat (STEPS x m)
 * holding every zone in [20, 24] C over STEPS steps of DT s from 21 degC under the same weather, every other
 * step active (its response read from the file ROWS: its width w, then the w x m numbers of F's zone-air rows
 * over z's air and film blocks, transposed).
 */
#include <stdio.h>
#include <stdlib.h>

#include "drive.h"

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: %s BLOCK STEPS DT NEW_DT B_HEAT\n", argv[0]);
        return 2;
    }
    double *block;
    bear_model *model = open_block(argv[1], &block);
    if (model == NULL)
        return 2;
    int n = bear_n_states(model), m = bear_n_zones(model), steps = atoi(argv[2]);
    double dt = atof(argv[3]), new_dt = atof(argv[4]);
    double *x = malloc(sizeof(double) * (size_t)n * 2), *q = malloc(sizeof(double) * (size_t)m * 2);
    double w[10], t2[2], act[2] = {120.0, 110.0};
    for (int i = 0; i < n; i++)
        x[i] = 21.0;
    for (int a = 0; a < m; a++)
        q[a] = q[m + a] = 100.0 * (a + 1);
    int status = 0;
    for (int k = 0; k < steps && !status; k++) {
        weather(k * dt, w);
        status = bear_step(model, dt, k * dt, x, w[0], w[1], w[2], w[3], w[4], q, 120.0, NULL, 1, 1, x);
    }
    for (int i = 0; i < n; i++)
        x[n + i] = x[i] + 1.0;
    t2[0] = steps * dt, t2[1] = steps * dt + 1800.0;
    weather(t2[0], w);
    weather(t2[1], w + 5);
    if (!status)
        status = bear_step_batch(model, dt, 2, t2, x, w, q, act, NULL, 1, 1, x);
    if (!status)
        status = bear_step(model, new_dt, t2[0], x, w[0], w[1], w[2], w[3], w[4], NULL, 120.0, q, 1, 0, x);
    if (status) {
        fprintf(stderr, "%s\n", bear_error(model));
        return 1;
    }
    for (int i = 0; i < 2 * n; i++)
        printf("%.17g\n", x[i]);
    double *t = malloc(sizeof(double) * (size_t)steps), *response_t = NULL;
    double *site = malloc(sizeof(double) * 6 * (size_t)steps), *q_other = malloc(sizeof(double) * (size_t)steps * m);
    double *heat = malloc(sizeof(double) * (size_t)steps * m);
    unsigned char *controlled = malloc((size_t)m), *active = malloc((size_t)steps);
    FILE *fb = fopen(argv[5], "r");
    double width = 0.0;
    if (fb != NULL && (fscanf(fb, "%lf", &width) != 1 || width < m || width > 1e7)) {
        fclose(fb);
        fb = NULL;
    }
    if (fb != NULL)
        response_t = malloc(sizeof(double) * (size_t)m * (size_t)width);
    for (long i = 0; fb != NULL && i < (long)m * (long)width; i++)
        if (fscanf(fb, "%lf", &response_t[i]) != 1) {
            fclose(fb);
            fb = NULL;
        }
    if (fb == NULL) {
        fprintf(stderr, "cannot read %s\n", argv[5]);
        return 2;
    }
    fclose(fb);
    for (int k = 0; k < steps; k++) {
        t[k] = k * dt;
        weather(t[k], site + 6 * k);
        site[6 * k + 5] = 120.0;
        active[k] = k % 2 == 0;
        for (int a = 0; a < m; a++)
            q_other[(size_t)k * m + a] = q[a];
    }
    for (int a = 0; a < m; a++)
        controlled[a] = 1;
    for (int i = 0; i < n; i++)
        x[i] = 21.0;
    if (bear_ideal_loads(model, dt, steps, t, x, site, q_other, NULL, 1, response_t, controlled, 20.0, 24.0, active,
                         heat)) {
        fprintf(stderr, "%s\n", bear_error(model));
        return 1;
    }
    for (int i = 0; i < steps * m; i++)
        printf("%.17g\n", heat[i]);
    bear_close(model);
    free(x);
    free(q);
    free(block);
    free(response_t);
    free(t);
    free(site);
    free(q_other);
    free(heat);
    free(controlled);
    free(active);
    return 0;
}
