/* qpik's screened collision rows as a loop over the watched pairs (see
   qpik/collision/dispatch.py). The pieces it calls (each frame's Jacobian, each shape's
   placing, the poses ahead, the braking room, a moving obstacle's pose ahead, and each
   kind of pair's exact-distance and near functions) are CasADi's generated code, compiled
   in the same unit. What differs from one model to the next comes from a generated header
   of #defines, written before this file:

   sizes    NQ joints, NROW rows, NPAIR pairs, NOBSTACLE obstacles, NSHAPE robot shapes,
            NFRAME frames that carry them, NIN inputs (the last: the kinematics vector)
   offsets  FRAMES, AXES, SCREEN: where the frame poses, the joint axes and points, and the
            pairs' lower bounds start in the kinematics vector
   slots    SLOT_MIN, SLOT_INFLUENCE, SLOT_GAIN in the constraint's parameter array
   band     CONTACT_BAND (m above the minimum distance where the second order is read)
   names    QPIK_ROWS and QPIK_ROWS_WORK (this function and its work sizes), QPIK_AHEAD,
            QPIK_MOVING, and QPIK_ROOM where acceleration limits make the room more than 0
            (qd_prev, dt, each obstacle's array -> NOBSTACLE + 1 rooms: the robot's own
            pairs', then each obstacle's)
   tables   QPIK_GAPS and QPIK_NEARS (each kind's functions; a 0 gap: the bound is the
            exact screen), QPIK_JACOBIANS (by frame), QPIK_PLACING and QPIK_SHAPE_FRAME (by
            shape), QPIK_WORKS (every called function's _work), QPIK_SIZES (the shapes'
            dimensions, one after the other) and QPIK_PAIRS (a qpik_pair each). */
#include <math.h>

typedef int (*qpik_function)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*qpik_work)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

typedef struct {
  int kind;                /* the pair's kind: its functions in qpik_gap and qpik_near */
  int row;                 /* its first row */
  int a_shape, a_frame;    /* a: a robot shape and its frame */
  int b_shape, b_frame;    /* b: the same, or -1 for an obstacle */
  int b_obstacle;          /* b's obstacle, or -1 */
  int a_size, b_size;      /* where the shapes' dimensions start in qpik_sizes */
  casadi_real floor;       /* the pair's own minimum distance, or INFINITY */
} qpik_pair;

static const qpik_function qpik_gap[] = {QPIK_GAPS};
static const qpik_function qpik_near[] = {QPIK_NEARS};
static const qpik_function qpik_jacobian[] = {QPIK_JACOBIANS};
static const qpik_function qpik_place[] = {QPIK_PLACING};
static const int qpik_shape_frame[] = {QPIK_SHAPE_FRAME};
static const casadi_real qpik_sizes[] = {QPIK_SIZES};
static const qpik_pair qpik_pairs[] = {QPIK_PAIRS};

/* The pose of shape s, placed from its frame's pose (now, or where the last command leads)
   on first use in a call. */
static const casadi_real* qpik_shape_pose(long s, const casadi_real* frames, casadi_real* poses,
                                          int* known, const casadi_real** sub_arg,
                                          casadi_real** sub_res, casadi_int* iw, casadi_real* w) {
  if (!known[s]) {
    sub_arg[0] = frames + 16 * qpik_shape_frame[s];
    sub_res[0] = poses + 16 * s;
    qpik_place[s](sub_arg, sub_res, iw, w, 0);
    known[s] = 1;
  }
  return poses + 16 * s;
}

/* inputs q, dt, qd_prev, params, obstacles, kinematics; outputs C (rows x n, row-major), l, u,
   contact, floor. One loop over the pairs, each read only as far as its distance asks for
   (its bound, its exact distance, its rows): the pieces of the loop share its scratch
   space and per-call memos, so it stays one function. */
CASADI_SYMBOL_EXPORT int QPIK_ROWS(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                                   casadi_real* w, int mem) {
  const casadi_real** sub_arg = arg + NIN;
  casadi_real** sub_res = res + 5;
  const casadi_real* kin = arg[NIN - 1];  /* the kinematics, from the problem's function */
  casadi_real *ahead = w, *pose = ahead + 16 * NFRAME;
  casadi_real *pose_ahead = pose + 16 * NSHAPE, *zeros = pose_ahead + 16 * NSHAPE;
  casadi_real *obstacle_pose = zeros + 6 * NQ, *obstacle_ahead = obstacle_pose + 16 * NOBSTACLE;
  casadi_real *jacobian = obstacle_ahead + 16 * NOBSTACLE;
  casadi_real *sub_w = jacobian + 6 * NQ * NFRAME + 1;
  const casadi_real *screen = kin + SCREEN, *frames = kin + FRAMES, *leading;
  casadi_real params[3], own[3], distance, touching, room[NOBSTACLE + 1], contact = 0.0;
  int known[NFRAME], placed[NSHAPE], placed_ahead[NSHAPE], moved[NOBSTACLE + 1];  /* in this call */
  long i, j, k;
  (void)mem;
  params[0] = arg[3][SLOT_MIN]; params[1] = arg[3][SLOT_INFLUENCE]; params[2] = arg[3][SLOT_GAIN];
  /* braking room beyond the influence distance, from qd_prev: the robot's own pairs', then
     each obstacle's pairs' (which adds the obstacle's travel while the arm reacts) */
  for (k = 0; k <= NOBSTACLE; ++k) room[k] = 0.0;
#ifdef QPIK_ROOM
  sub_arg[0] = arg[2]; sub_arg[1] = arg[1];
  for (k = 0; k < NOBSTACLE; ++k) sub_arg[2 + k] = arg[4 + k];
  sub_res[0] = room;
  QPIK_ROOM(sub_arg, sub_res, iw, sub_w, 0);
#endif
  /* the poses where the last command leads are read only within the contact band, which
     no pair can be in while its lower bound is above it */
  for (k = 0; k < NPAIR && !(screen[k] < params[0] + CONTACT_BAND); ++k) {}
  if (k < NPAIR) {
    sub_arg[0] = arg[0]; sub_arg[1] = arg[1]; sub_arg[2] = arg[2];
    for (i = 0; i < NFRAME; ++i) sub_res[i] = ahead + 16 * i;
    QPIK_AHEAD(sub_arg, sub_res, iw, sub_w, 0);
    leading = ahead;
  } else {
    leading = frames;  /* not read */
  }
  for (i = 0; i < 6 * NQ; ++i) zeros[i] = 0.0;
  for (k = 0; k < NOBSTACLE; ++k)  /* each obstacle's pose is stored row-major */
    for (i = 0; i < 4; ++i)
      for (j = 0; j < 4; ++j) obstacle_pose[16 * k + 4 * j + i] = arg[4 + k][4 * i + j];
  /* (a row's floor is read only where its bound is on, so the floors of far pairs stay) */
  for (i = 0; i < NROW; ++i) { res[1][i] = -INFINITY; res[2][i] = INFINITY; }
  for (i = 0; i < NFRAME; ++i) known[i] = 0;
  for (i = 0; i < NSHAPE; ++i) placed[i] = placed_ahead[i] = 0;
  for (i = 0; i < NOBSTACLE; ++i) moved[i] = 0;
  for (k = 0; k < NPAIR; ++k) {
    const qpik_pair* p = qpik_pairs + k;
    const casadi_real *T_a, *T_b, *J_b, *o_b, *ahead_a, *ahead_b, *twist;
    own[0] = p->floor < params[0] ? p->floor : params[0];
    own[1] = params[1] + room[p->b_obstacle + 1]; own[2] = params[2];
    if (!(screen[k] < own[1])) continue;
    T_a = qpik_shape_pose(p->a_shape, frames, pose, placed, sub_arg, sub_res, iw, sub_w);
    if (p->b_shape < 0) {
      T_b = obstacle_pose + 16 * p->b_obstacle;
    } else {
      T_b = qpik_shape_pose(p->b_shape, frames, pose, placed, sub_arg, sub_res, iw, sub_w);
    }
    sub_arg[0] = qpik_sizes + p->a_size; sub_arg[1] = T_a;
    sub_arg[2] = qpik_sizes + p->b_size; sub_arg[3] = T_b;
    sub_res[0] = &distance;
    if (qpik_gap[p->kind]) {
      qpik_gap[p->kind](sub_arg, sub_res, iw, sub_w, 0);
      if (!(distance < own[1])) continue;
    }
    for (i = 0; i < 2; ++i) {  /* the Jacobians of the pair's frames, once per call */
      const long frame = i ? p->b_frame : p->a_frame;
      if (frame < 0 || known[frame]) continue;
      sub_arg[0] = kin + AXES; sub_arg[1] = kin + AXES + 3 * NQ;
      sub_arg[2] = frames + 16 * frame + 12;  /* the frame's origin */
      sub_res[0] = jacobian + 6 * NQ * frame;
      qpik_jacobian[frame](sub_arg, sub_res, iw, sub_w, 0);
      known[frame] = 1;
    }
    ahead_a = qpik_shape_pose(p->a_shape, leading, pose_ahead, placed_ahead, sub_arg, sub_res, iw, sub_w);
    if (p->b_shape < 0) {
      const long o = p->b_obstacle;
      if (!moved[o]) {  /* where the obstacle's twist takes it in a step, once per call */
        sub_arg[0] = arg[4 + o]; sub_arg[1] = arg[1]; sub_res[0] = obstacle_ahead + 16 * o;
        QPIK_MOVING(sub_arg, sub_res, iw, sub_w, 0);
        moved[o] = 1;
      }
      ahead_b = obstacle_ahead + 16 * o;
      J_b = o_b = zeros;
      twist = arg[4 + o] + 16;
    } else {
      ahead_b = qpik_shape_pose(p->b_shape, leading, pose_ahead, placed_ahead, sub_arg, sub_res, iw, sub_w);
      J_b = jacobian + 6 * NQ * p->b_frame;
      o_b = frames + 16 * p->b_frame + 12;
      twist = zeros;
    }
    sub_arg[0] = qpik_sizes + p->a_size; sub_arg[1] = T_a;
    sub_arg[2] = jacobian + 6 * NQ * p->a_frame;
    sub_arg[3] = frames + 16 * p->a_frame + 12;
    sub_arg[4] = ahead_a;
    sub_arg[5] = qpik_sizes + p->b_size; sub_arg[6] = T_b; sub_arg[7] = J_b;
    sub_arg[8] = o_b; sub_arg[9] = ahead_b; sub_arg[10] = twist; sub_arg[11] = own;
    sub_arg[12] = arg[1]; sub_arg[13] = arg[2];
    sub_res[0] = res[0] + NQ * p->row; sub_res[1] = res[1] + p->row;
    sub_res[2] = &touching; sub_res[3] = res[4] + p->row;
    qpik_near[p->kind](sub_arg, sub_res, iw, sub_w, 0);
    contact += touching;
  }
  res[3][0] = contact;
  return 0;
}

/* The work sizes: the loop's own scratch space, and the most any function it calls needs. */
CASADI_SYMBOL_EXPORT int QPIK_ROWS_WORK(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                                        casadi_int* sz_w) {
  static const qpik_work work[] = {QPIK_WORKS};
  casadi_int a, r, iw, w, most_a = 14, most_r = 4, most_iw = 0, most_w = 0;
  unsigned long k;
  for (k = 0; k < sizeof(work) / sizeof(work[0]); ++k) {
    work[k](&a, &r, &iw, &w);
    if (a > most_a) most_a = a;
    if (r > most_r) most_r = r;
    if (iw > most_iw) most_iw = iw;
    if (w > most_w) most_w = w;
  }
  *sz_arg = NIN + most_a; *sz_res = 5 + most_r; *sz_iw = most_iw;
  *sz_w = 16 * NFRAME + 32 * NSHAPE + 6 * NQ + 32 * NOBSTACLE + 6 * NQ * NFRAME + 1 + most_w;
  return 0;
}
