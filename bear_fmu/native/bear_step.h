/* The one step of a bear-fmu building model in portable C (C99 and libm only).
 *
 * It mirrors bear_fmu/model/step.py (Step.step) and, under the envelope physics, bear_fmu/model/gains.py
 * (EnvelopeGains.fill): x' = F z, z the step vector of bear_fmu/model/stepvector.py. Everything a building
 * needs comes in one flat, versioned data block written by bear_fmu/native/block.py.
 *
 * Units: SI inside, temperatures in degC, time in s since 1 January 00:00 of the schedules' year.
 * Every function returning int returns 0 on success, else non-zero with a message in bear_error(model).
 * A model is used by one thread at a time; several models may share one block.
 */
#ifndef BEAR_STEP_H
#define BEAR_STEP_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BEAR_BLOCK_VERSION 4

/* The blocks of z, in the order of stepvector.BLOCKS; the data block's "layout" entry gives each block's first
 * index and size. */
enum bear_block {
    BEAR_BLOCK_STATE, BEAR_BLOCK_WEATHER, BEAR_BLOCK_OCCUPANTS, BEAR_BLOCK_CONVECTIVE, BEAR_BLOCK_RADIANT,
    BEAR_BLOCK_SHORTWAVE, BEAR_BLOCK_SUN, BEAR_BLOCK_SKY, BEAR_BLOCK_AIR, BEAR_BLOCK_FILMS, BEAR_BLOCK_LINKS,
    BEAR_N_BLOCKS
};

enum bear_physics { BEAR_CLASSIC = 0, BEAR_PAPER = 1, BEAR_ENVELOPE = 2 };

typedef struct bear_model bear_model;

/* A model on a data block of `size` bytes, which must stay valid and unchanged until bear_close and start at an
 * 8-byte boundary. NULL on failure, with the reason in error[0..error_size) (if error is not NULL). */
bear_model *bear_open(const void *block, size_t size, char *error, size_t error_size);

/* Frees the model (not the block). NULL is allowed. */
void bear_close(bear_model *model);

/* The last error message of this model ("" if none). */
const char *bear_error(const bear_model *model);

int bear_n_states(const bear_model *model);   /* n: zone air temperatures first, then mass nodes */
int bear_n_zones(const bear_model *model);    /* m */
int bear_size(const bear_model *model);       /* length of the step vector z */
int bear_physics(const bear_model *model);    /* enum bear_physics */

/* (n x m, row-major): each state per degree of each zone's air at conduction equilibrium (the start state of
 * zone temperatures T is spread @ T). */
const double *bear_spread(const bear_model *model);

/* What built this library: the compiler, whether it optimised, and the widest x86 vector instructions it assumes
 * (a binary for distribution must assume no more than x86-64's baseline, SSE2). */
const char *bear_build_info(void);

/* The occupants' sensible heat per person (W) at activity (W/person) and air temperature t (degC):
 * EnergyPlus's polynomial, as bear_fmu/model/occupancy.py's sensible_heat. */
double bear_sensible_heat(double activity, double t);

/* Its part that is not linear in t (W/person): occupancy.py's sensible_heat_nonlinear, BEAR's Q_occ_poly. */
double bear_sensible_heat_nonlinear(double activity, double t);

/* The scheduled occupants' sensible heat per zone (m, W) at time t and zone air temperatures t_air (m, degC):
 * the envelope's people times EnergyPlus's polynomial clipped to [0, activity] (gains.EnvelopeGains.people_heat);
 * zeros under the other physics or without schedules. */
int bear_people_heat(bear_model *model, double t, const double *t_air, double *heat);

/* One step of dt s from state x (n) at time t: weather T_out, T_ground (degC), ghi, dni, dhi (W/m2); q_air (m)
 * the heat per zone air node (W; NULL: none); activity in W/person; occupants (m) people per zone replacing the
 * nominal full_occ (NULL: the nominal); internal_gains, people: the envelope's scheduled lights/equipment and
 * occupants (ignored by the other physics). x_next (n) may be x. */
int bear_step(bear_model *model, double dt, double t, const double *x, double t_out, double t_ground, double ghi,
              double dni, double dhi, const double *q_air, double activity, const double *occupants,
              int internal_gains, int people, double *x_next);

/* The same step under a first-order hold of the weather: end = {T_out, ghi, dni, dhi} at t + dt, the weather
 * ramping linearly from its values at t to them over the step (step.Step.step's end), z's heat of the state
 * ramping to its value at the end state the step predicts; the step must lie within t's hour, whose schedules
 * and ground temperature it holds. */
int bear_step_ramp(bear_model *model, double dt, double t, const double *x, double t_out, double t_ground,
                   double ghi, double dni, double dhi, const double *end, const double *q_air, double activity,
                   const double *occupants, int internal_gains, int people, double *x_next);

/* The step vector z (size) of that step, which x_next = F z takes on: what bear_step computes before its
 * product (its heat entries are affine in q_air). */
int bear_vector(bear_model *model, double t, const double *x, double t_out, double t_ground, double ghi, double dni,
                double dhi, const double *q_air, double activity, const double *occupants, int internal_gains,
                int people, double *z);

/* `copies` steps at once: t (copies), x (copies x n), weather (copies x 5: T_out, T_ground, ghi, dni, dhi),
 * q_air (copies x m or NULL), activity (copies), occupants (copies x m or NULL); x_next (copies x n) may be x. */
int bear_step_batch(bear_model *model, double dt, int copies, const double *t, const double *x,
                    const double *weather, const double *q_air, const double *activity, const double *occupants,
                    int internal_gains, int people, double *x_next);

/* The validation harness's ideal controller over `steps` steps of dt s (bear_fmu/validation/compare.py, whose numpy
 * loop is the reference): from state x (n, left at the last step's end), per step k at time t[k] with the site
 * inputs site (steps x 6: T_out, T_ground, ghi, dni, dhi, activity), the zones' other heat q_other (steps x m, W)
 * and occupants (steps x m, NULL: the nominal), the heat q (steps x m, W, + heating) that brings every controlled
 * zone (controlled, m flags) whose free end-of-step air temperature leaves [heating, cooling] to the band's
 * nearest bound, the zones out of band solved together; none on steps whose active[k] is 0. response_t ((m +
 * films) x m): F's zone-air rows over z's air and film blocks, transposed (a zone's column contiguous), which with
 * what one more W at each air node changes in those blocks (its airflow term, its inside films' settling) give
 * the zones' response to their heat. */
int bear_ideal_loads(bear_model *model, double dt, int steps, const double *t, double *x, const double *site,
                     const double *q_other, const double *occupants, int internal_gains, const double *response_t,
                     const unsigned char *controlled, double heating, double cooling, const unsigned char *active,
                     double *q);

/* One step of that controller from a state it is given (the stepping model's own, e.g. an FMU's): the heat q (m,
 * W) of the step of dt s from x at time t (site: 6 inputs, q_other and occupants: m each), as bear_ideal_loads's
 * step with active 1 gives it; x is left as it is and no step is taken. */
int bear_ideal_heat(bear_model *model, double dt, double t, const double *x, const double *site, const double *q_other,
                    const double *occupants, int internal_gains, const double *response_t,
                    const unsigned char *controlled, double heating, double cooling, double *q);

/* F (n x size, row-major) of a step of dt s: the block's own where it holds dt, else computed here (modal, or a
 * scaling-and-squaring Pade exponential). */
int bear_transition(bear_model *model, double dt, double *F);

#ifdef __cplusplus
}
#endif

#endif
