/* The path energy of mmplan.costs.energy, compiled: what refinement prices thousands of times.

   mm_path_J(P, n, p, m, heading_in) is PathPricer.total_J (path_energy(...).total_J) of the n
   waypoints p (n x 3, m) with modes m, entered with heading_in (NaN: none), for worlds whose
   surfaces all walk alike.  mm_trial_J prices the moves of a refinement attempt: the path with
   its waypoints ks replaced by each trial's points.

   Every value is computed by the operations of the Python reference, in its order, on the same
   doubles: +, -, *, / and sqrt are correctly rounded IEEE operations; acos, atan2 and remainder
   are libm's, as Python's math module calls them (remainder is exact in IEEE arithmetic); min
   and max are written as the comparisons Python's builtins make.  Built without -ffast-math and
   with -ffp-contract=off (no fused multiply-adds), so the floats are the Python ones bit for bit;
   tests/costs/test_compiled_price.py holds the two to hex equality.  A heading is NaN for the
   Python None (a real heading, atan2 of finite numbers, is never NaN). */

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    double walk_J_per_m;       /* c_w */
    double turn_J_per_rad;
    double turn_in_place_rad;
    double walk_run_J;
    double hover_power_W;      /* P_f */
    double climb_J_per_m;      /* c_z */
    double transition_J;       /* C_t */
    double takeoff_J;
    double landing_J;
    double flight_speed_mps;
    double accel_mps2;         /* the flight profile's, when has_profile */
    double corner_min_frac;
    double lateral_accel_mps2; /* when has_lateral */
    double takeoff_height_m;
    double approach_height_m;
    double yaw_rate_radps;
    double heading_min_frac;   /* costs.energy.FLY_HEADING_MIN_FRAC */
    int has_profile;
    int has_lateral;
    int walk_mode;             /* Mode.WALK.index */
} Params;

static const double TWO_PI = 2.0 * M_PI;

static double dist3(const double *a, const double *b)
{
    double x = b[0] - a[0], y = b[1] - a[1], z = b[2] - a[2];
    return sqrt(x * x + y * y + z * z);
}

static double heading_of(const double *a, const double *b)
{
    double dx = b[0] - a[0], dy = b[1] - a[1];
    return sqrt(dx * dx + dy * dy) > 1e-6 ? atan2(dy, dx) : NAN;
}

static double turn_J(const Params *P, double before, double after)
{
    if (isnan(before) || isnan(after) || P->turn_J_per_rad == 0.0)
        return 0.0;
    double angle = fabs(remainder(after - before, TWO_PI));
    return angle > P->turn_in_place_rad ? P->turn_J_per_rad * angle : 0.0;
}

static double corner_mps(const double *a, const double *b, double la, double lb, const Params *P)
{
    double cosv = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (la * lb);
    cosv = cosv > -1.0 ? cosv : -1.0;
    cosv = cosv < 1.0 ? cosv : 1.0;
    double frac = 1.0 - acos(cosv) / M_PI;
    double v = P->flight_speed_mps * (frac > P->corner_min_frac ? frac : P->corner_min_frac);
    if (!P->has_lateral || cosv == 1.0)
        return v;
    double half_m = 0.5 * (la < lb ? la : lb);
    double v_lat = sqrt(P->lateral_accel_mps2 * half_m * sqrt((1.0 + cosv) / (1.0 - cosv)));
    return v_lat < v ? v_lat : v;
}

static double segment_time_s(double length_m, double u0, double u1, double v_max, double accel)
{
    if (length_m <= 0.0)
        return 0.0;
    double square = accel * length_m + 0.5 * (u0 * u0 + u1 * u1);
    double peak = sqrt(square > 0.0 ? square : 0.0);
    double v_peak = peak < v_max ? peak : v_max;
    double ramps_m = (2.0 * v_peak * v_peak - u0 * u0 - u1 * u1) / (2.0 * accel);
    double cruise_m = length_m - ramps_m;
    cruise_m = cruise_m > 0.0 ? cruise_m : 0.0;
    return (v_peak - u0) / accel + (v_peak - u1) / accel + cruise_m / v_peak;
}

/* Scratch for one flight's controller polyline: at most n + 2 points (a take-off point is added). */
typedef struct {
    double *poly, *seg, *len, *caps, *fwd, *u;
} Scratch;

static void heading_fold(double *heading, double target, double t, double rate)
{
    if (isnan(*heading)) {
        *heading = target;
        return;
    }
    double r = remainder(target - *heading, TWO_PI);
    double hi = rate * t, lo = -rate * t;
    double m = r < hi ? r : hi;      /* min(hi, r) */
    *heading += m > lo ? m : lo;     /* max(lo, m) */
}

/* The flight over waypoints i..j: its six terms; *arrival becomes the heading it lands with when onward. */
static void flight_terms(const Params *P, const double *p, const int *m, int i, int j, int onward, double *arrival, double *terms, Scratch *S)
{
    const int W = P->walk_mode;
    double length = 0.0, climb_m = 0.0, first = NAN, last = NAN;
    int ups = 0, downs = 0;
    for (int k = i; k < j; k++) {
        const double *a = p + 3 * k, *b = p + 3 * (k + 1);
        length += dist3(a, b);
        double rise = b[2] - a[2];
        climb_m += 0.0 > rise ? 0.0 : rise;  /* max(rise, 0.0) */
        double h = heading_of(a, b);
        if (!isnan(h)) {
            if (isnan(first))
                first = h;
            last = h;
        }
        ups += m[k] == W && m[k + 1] != W;
        downs += m[k] != W && m[k + 1] == W;
    }
    double fly_s = 0.0;
    double heading = onward ? (isnan(*arrival) ? first : *arrival) : NAN;
    if (P->has_profile) {
        /* the polyline: vertical take-off from a walk start, the fly waypoints, an approach point above a walk end */
        int takes_off = m[i] == W, lands = m[j] == W, np = 0;
        double *q = S->poly;
        memcpy(q, p + 3 * i, 3 * sizeof(double));
        np = 1;
        if (takes_off) {
            q[3] = p[3 * i], q[4] = p[3 * i + 1], q[5] = p[3 * i + 2] + P->takeoff_height_m;
            np = 2;
        }
        for (int k = i + 1; k < j; k++, np++)
            memcpy(q + 3 * np, p + 3 * k, 3 * sizeof(double));
        memcpy(q + 3 * np, p + 3 * j, 3 * sizeof(double));
        if (lands)
            q[3 * np + 2] += P->approach_height_m;
        np++;
        /* the points within 1e-6 m of the one kept before them dropped */
        int nd = 1;
        for (int k = 1; k < np; k++) {
            if (dist3(q + 3 * (nd - 1), q + 3 * k) > 1e-6) {
                if (nd != k)
                    memcpy(q + 3 * nd, q + 3 * k, 3 * sizeof(double));
                nd++;
            }
        }
        if (nd >= 2) {
            double *seg = S->seg, *len = S->len, *caps = S->caps, *fwd = S->fwd, *u = S->u;
            double v = P->flight_speed_mps, acc = P->accel_mps2;
            for (int k = 0; k < nd - 1; k++) {
                const double *a = q + 3 * k, *b = q + 3 * (k + 1);
                double x = b[0] - a[0], y = b[1] - a[1], z = b[2] - a[2];
                seg[3 * k] = x, seg[3 * k + 1] = y, seg[3 * k + 2] = z;
                len[k] = sqrt(x * x + y * y + z * z);
            }
            caps[0] = caps[nd - 1] = 0.0;
            for (int k = 1; k < nd - 1; k++)
                caps[k] = corner_mps(seg + 3 * (k - 1), seg + 3 * k, len[k - 1], len[k], P);
            memcpy(fwd, caps, nd * sizeof(double));
            for (int k = 1; k < nd; k++) {  /* forward: what acceleration can reach */
                double w = sqrt(fwd[k - 1] * fwd[k - 1] + 2.0 * acc * len[k - 1]);
                if (w < fwd[k])
                    fwd[k] = w;
            }
            memcpy(u, fwd, nd * sizeof(double));
            for (int k = nd - 2; k >= 0; k--) {  /* backward: what deceleration allows */
                double w = sqrt(u[k + 1] * u[k + 1] + 2.0 * acc * len[k]);
                if (w < u[k])
                    u[k] = w;
            }
            for (int k = 0; k < nd - 1; k++) {
                double t = segment_time_s(len[k], u[k], u[k + 1], v, acc);
                fly_s += t;
                if (onward) {  /* the reference yaws toward each edge at least heading_min_frac horizontal */
                    double dx = seg[3 * k], dy = seg[3 * k + 1], dz = seg[3 * k + 2];
                    if (sqrt(dx * dx + dy * dy) > P->heading_min_frac * sqrt(dx * dx + dy * dy + dz * dz))
                        heading_fold(&heading, atan2(dy, dx), t, P->yaw_rate_radps);
                }
            }
        }
    } else {
        fly_s = length / P->flight_speed_mps;
        if (onward && !isnan(last))
            heading = last;
    }
    double fixed = P->transition_J * (double)(ups + downs) + P->takeoff_J * (double)ups + P->landing_J * (double)downs;
    terms[0] = 0.0, terms[1] = P->hover_power_W * fly_s, terms[2] = P->climb_J_per_m * climb_m;
    terms[3] = fixed, terms[4] = 0.0, terms[5] = 0.0;
    *arrival = heading;
}

/* The walk over waypoints i..j entered with *arrival: its six terms; *arrival becomes its last heading. */
static void walk_terms(const Params *P, const double *p, int i, int j, double *arrival, double *terms)
{
    double heading = *arrival, turn = 0.0, length = 0.0;
    for (int k = i; k < j; k++) {
        const double *a = p + 3 * k, *b = p + 3 * (k + 1);
        double h = heading_of(a, b);
        if (!isnan(h)) {
            turn += turn_J(P, heading, h);
            heading = h;
        }
        length += dist3(a, b);
    }
    terms[0] = P->walk_J_per_m * length, terms[1] = terms[2] = terms[3] = 0.0;
    terms[4] = turn, terms[5] = length > 0.0 ? P->walk_run_J : 0.0;
    *arrival = heading;
}

static double path_J(const Params *P, int n, const double *p, const int *m, double heading_in, Scratch *S)
{
    const int W = P->walk_mode;
    double sums[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, terms[6];
    double arrival = heading_in;
    int i = 0;
    while (i < n - 1) {  /* maximal runs of walk edges (both ends walk) or fly edges */
        int walks = m[i] == W && m[i + 1] == W, j = i + 1;
        while (j < n - 1 && (m[j] == W && m[j + 1] == W) == walks)
            j++;
        if (walks)
            walk_terms(P, p, i, j, &arrival, terms);
        else
            flight_terms(P, p, m, i, j, j < n - 1, &arrival, terms, S);
        for (int t = 0; t < 6; t++)
            sums[t] += terms[t];
        i = j;
    }
    return sums[0] + sums[1] + sums[2] + sums[3] + sums[4] + sums[5];
}

static int scratch_alloc(Scratch *S, int n)
{
    size_t pts = (size_t)(n + 2);
    S->poly = malloc(sizeof(double) * (3 * pts + 3 * pts + 4 * pts));
    if (!S->poly)
        return -1;
    S->seg = S->poly + 3 * pts;
    S->len = S->seg + 3 * pts;
    S->caps = S->len + pts;
    S->fwd = S->caps + pts;
    S->u = S->fwd + pts;
    return 0;
}

/* The energy of one path into *out; -1 if memory ran out. */
int mm_path_J(const Params *P, int n, const double *p, const int *m, double heading_in, double *out)
{
    Scratch S;
    if (scratch_alloc(&S, n))
        return -1;
    *out = path_J(P, n, p, m, heading_in, &S);
    free(S.poly);
    return 0;
}

/* out[d] = the energy of the path with waypoint ks[c] at moved[(d * stride + c) * 3 ...] for c < nk,
   for each of the nd trials (a trial's row holds stride >= nk points); -1 if memory ran out. */
int mm_trial_J(const Params *P, int n, const double *p, const int *m, double heading_in, int nk, const int *ks, int nd, int stride, const double *moved, double *out)
{
    Scratch S;
    if (scratch_alloc(&S, n))
        return -1;
    double *work = malloc(sizeof(double) * 3 * (size_t)(n > 0 ? n : 1));
    if (!work) {
        free(S.poly);
        return -1;
    }
    memcpy(work, p, sizeof(double) * 3 * (size_t)n);
    for (int d = 0; d < nd; d++) {
        for (int c = 0; c < nk; c++)
            memcpy(work + 3 * ks[c], moved + 3 * ((size_t)d * stride + c), 3 * sizeof(double));
        out[d] = path_J(P, n, work, m, heading_in, &S);
    }
    free(work);
    free(S.poly);
    return 0;
}
