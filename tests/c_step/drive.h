/* What the C drivers of the sanitizer and valgrind tests share: a data block read from a file, and the synthetic
 * weather of tests/test_cstep.py. */
#ifndef DRIVE_H
#define DRIVE_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "bear_step.h"

/* The weather (degC, W/m2) at t s: T_out, T_ground, ghi, dni, dhi; a day's swing of 24 K and a sun of 600 W/m2. */
static void weather(double t, double w[5])
{
    double day = sin(2.0 * 3.14159265358979323846 * t / 86400.0);
    w[0] = 10.0 + 12.0 * day;
    w[1] = 12.0;
    w[2] = day > 0.0 ? 600.0 * day : 0.0;
    w[3] = day > 0.0 ? 500.0 * day : 0.0;
    w[4] = day > 0.0 ? 120.0 * day : 0.0;
}

/* The model on the data block in file `path`, read into *block (the caller frees it after bear_close); NULL with
 * the reason on stderr. */
static bear_model *open_block(const char *path, double **block)
{
    FILE *f = fopen(path, "rb");
    *block = NULL;
    if (f == NULL || fseek(f, 0, SEEK_END) != 0) {
        fprintf(stderr, "cannot read %s\n", path);
        return NULL;
    }
    long size = ftell(f);
    rewind(f);
    *block = malloc((size_t)size + 8);
    if (*block == NULL || fread(*block, 1, (size_t)size, f) != (size_t)size) {
        fprintf(stderr, "cannot read %s\n", path);
        fclose(f);
        return NULL;
    }
    fclose(f);
    char error[512];
    bear_model *model = bear_open(*block, (size_t)size, error, sizeof error);
    if (model == NULL)
        fprintf(stderr, "%s\n", error);
    return model;
}

#endif
