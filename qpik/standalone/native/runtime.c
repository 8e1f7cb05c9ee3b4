/* qpik's exported controller: the workspace, its set-up and the step (see
   qpik/standalone/library.py). Compiled after the export's plan (<name>_plan.h: sizes,
   the initial data, where every buffer lies in the workspace's data, the parameters),
   DAQP's headers and qpik's step (native/step.c), which it drives as the Python package
   does. Every buffer is in the caller's workspace; DAQP allocates its own arrays in
   QPIK_API(init) and nothing allocates after it. */
#include <string.h>

#define QPIK_M (QPIK_NQ + QPIK_RMAX + QPIK_NQ) /* a DAQP problem's most constraints */
#define QPIK_UPDATE_ALL 15                     /* DAQP_UPDATE_Rinv | _M | _v | _d */
#define QPIK_SENSE_EQUALITY 5                  /* DAQP's ACTIVE | IMMUTABLE */

/* one DAQP workspace and its problem, for one level and one count of equality rows */
typedef struct {
  DAQPWorkspace work;
  DAQPProblem problem;
  DAQPResult result;
  qpik_daqp call;
  double lower[QPIK_M], upper[QPIK_M], rows[QPIK_M * QPIK_NQ], x[QPIK_NQ], lam[QPIK_M];
  int sense[QPIK_M];
} qpik_slot;

struct QPIK_API(workspace) {
  double data[QPIK_DATA];
  const casadi_real* arg[QPIK_ARGS];
  casadi_real* res[QPIK_RESULTS];
  casadi_int iw[QPIK_IW];
  casadi_real w[QPIK_W];
  qpik_piece pieces[QPIK_PIECES];
  qpik_level levels[QPIK_LEVELS];
  const double* contacts[QPIK_CONTACTS + 1];
  long kept[QPIK_KEPT + 1];
  qpik_slot slots[QPIK_SLOTS];
  qpik_daqp* calls[QPIK_SLOTS];
  double identity[QPIK_NQ * QPIK_NQ], zeros[QPIK_NQ];
  qpik_step step;
  long group; /* the packed rows' capacity in use, as an index of qpik_capacities */
  /* each obstacle's pose when its twist was last written (or at init), and whether its pose
     has changed since: the library estimates no twist, so a step then refuses */
  double obstacle_poses[QPIK_OBSTACLES + 1][16];
  int obstacle_moved[QPIK_OBSTACLES + 1];
  /* the targets not yet written (a task without one: Controller.step raises until it has
     one), and how many: a step refuses while any is */
  unsigned char unset[QPIK_PARAMETERS + 1];
  long unset_count;
  int ready;
};

/* after a write at `offset`: an obstacle's pose that changed, or its twist (its pose known) */
static void qpik_obstacle_written(QPIK_API(workspace) * ws, long offset) {
  long i;
  for (i = 0; i < QPIK_OBSTACLES; ++i) {
    const qpik_obstacle_plan* p = &qpik_obstacle_plans[i];
    if (offset == p->pose)
      ws->obstacle_moved[i] |= memcmp(ws->obstacle_poses[i], ws->data + p->pose, sizeof(ws->obstacle_poses[i])) != 0;
    if (offset == p->twist || offset == -1) {
      memcpy(ws->obstacle_poses[i], ws->data + p->pose, sizeof(ws->obstacle_poses[i]));
      ws->obstacle_moved[i] = 0;
    }
  }
}

static double* qpik_at(QPIK_API(workspace) * ws, long offset) {
  return offset < 0 ? NULL : ws->data + offset;
}

/* A slot's DAQP set up on a well-posed stand-in problem (the identity, unit rows, bounds
   +-1, equalities at 0), then aimed at the level's data, which a step refreshes in full
   before every solve: the Python package sets its workspaces up on the same stand-in
   (qpik/solvers/daqp_native.py, NativeDaqp._set_up), so that both start alike. DAQP's
   set-up flag. */
static int qpik_slot_setup(QPIK_API(workspace) * ws, qpik_slot* slot, const qpik_level* level, long r,
                           long e) {
  long n = QPIK_NQ, m = n + r + e, i;
  qpik_daqp* c = &slot->call;
  int flag;
  c->update = (qpik_update_fn)daqp_update_ldp;
  c->solve = (qpik_solve_fn)daqp_solve;
  c->deactivate = (qpik_deactivate_fn)daqp_deactivate_constraints;
  c->work = &slot->work;
  c->problem = &slot->problem;
  c->result = &slot->result;
  c->lb = ws->step.lb;
  c->ub = ws->step.ub;
  c->C = level->C;
  c->l = level->l;
  c->u = level->u;
  c->A = level->A;
  c->b = level->b;
  c->lower = slot->lower;
  c->upper = slot->upper;
  c->rows = r + e ? slot->rows : NULL;
  c->exitflag = &slot->result.exitflag;
  c->n = n;
  c->r = r;
  c->e = e;
  c->mask = QPIK_UPDATE_ALL;
  slot->result.x = slot->x;
  slot->result.lam = slot->lam;
  for (i = 0; i < m; ++i) {
    slot->sense[i] = i < n + r ? 0 : QPIK_SENSE_EQUALITY;
    slot->lower[i] = i < n + r ? -1.0 : 0.0;
    slot->upper[i] = i < n + r ? 1.0 : 0.0;
  }
  for (i = 0; i < (r + e) * n; ++i) slot->rows[i] = (i % n) == (i / n) % n ? 1.0 : 0.0;
  slot->problem.n = (int)n;
  slot->problem.m = (int)m;
  slot->problem.ms = (int)n;
  slot->problem.H = ws->identity;
  slot->problem.f = ws->zeros;
  slot->problem.A = r + e ? slot->rows : NULL;
  slot->problem.bupper = slot->upper;
  slot->problem.blower = slot->lower;
  slot->problem.sense = slot->sense;
  allocate_daqp_settings(&slot->work);
  flag = setup_daqp_main(&slot->problem, &slot->work, NULL, 0);
  c->pivot_tol = slot->work.settings ? &slot->work.settings->pivot_tol : NULL;
  slot->problem.H = (double*)level->H;
  slot->problem.f = (double*)level->g;
  return flag;
}

static int qpik_grow(void* context);

static void qpik_pointers(QPIK_API(workspace) * ws) {
  long i;
  qpik_step* s = &ws->step;
  for (i = 0; i < QPIK_ARGS; ++i) ws->arg[i] = qpik_at(ws, qpik_arg_at[i]);
  for (i = 0; i < QPIK_RESULTS; ++i) ws->res[i] = qpik_at(ws, qpik_res_at[i]);
  for (i = 0; i < QPIK_PIECES; ++i) {
    const qpik_piece_plan* p = &qpik_piece_plans[i];
    ws->pieces[i].function = p->function;
    ws->pieces[i].arg = ws->arg + p->arg;
    ws->pieces[i].res = ws->res + p->res;
    ws->pieces[i].iw = ws->iw + p->iw;
    ws->pieces[i].w = ws->w + p->w;
  }
  for (i = 0; i < QPIK_CONTACTS; ++i) ws->contacts[i] = qpik_at(ws, qpik_contact_at[i]);
  s->pieces = ws->pieces;
  s->levels = ws->levels;
  s->lb = qpik_at(ws, qpik_step_at[0]);
  s->ub = qpik_at(ws, qpik_step_at[1]);
  s->gap = qpik_at(ws, qpik_step_at[2]);
  s->input_sum = qpik_at(ws, qpik_step_at[3]);
  s->count = qpik_at(ws, qpik_step_at[4]);
  s->capacity = qpik_at(ws, qpik_step_at[5]);
  s->contacts = ws->contacts;
  s->dt = qpik_at(ws, qpik_step_at[6]);
  s->qd_prev = qpik_at(ws, qpik_step_at[7]);
  s->qd = qpik_at(ws, qpik_step_at[8]);
  s->x = qpik_at(ws, qpik_step_at[9]);
  s->report = qpik_at(ws, qpik_step_at[10]);
  s->work = qpik_at(ws, qpik_step_at[11]);
  s->l = qpik_at(ws, qpik_step_at[12]);
  s->u = qpik_at(ws, qpik_step_at[13]);
  s->before_l = qpik_at(ws, qpik_step_at[14]);
  s->before_u = qpik_at(ws, qpik_step_at[15]);
  s->last = qpik_at(ws, qpik_step_at[16]);
  s->n = QPIK_NQ;
  s->pieces_count = QPIK_PIECES;
  s->levels_count = QPIK_LEVELS;
  s->contacts_count = QPIK_CONTACTS;
  s->rows = QPIK_ROWS;
  s->stages = QPIK_STAGES;
  s->bound_tol2 = QPIK_BOUND_TOL2;
  s->same_command = QPIK_SAME_COMMAND;
  s->keep_above = 1;
  s->grow = qpik_grow;
  s->grow_context = ws;
}

/* level k's QPs sized for the capacity group g: its DAQP call (the top level) or its calls
   for each count of frozen rows, to be picked at the next step */
static void qpik_aim_levels(QPIK_API(workspace) * ws, long g) {
  long k;
  ws->group = g;
  for (k = 0; k < QPIK_LEVELS; ++k) {
    const qpik_level_plan* p = &qpik_level_plans[k];
    qpik_level* level = &ws->levels[k];
    qpik_daqp** calls = ws->calls + p->slot + g * p->slots;
    level->r = qpik_capacities[g];
    level->daqp = k ? NULL : calls[0];
    if (!k && calls[0]->deactivate) calls[0]->deactivate(calls[0]->work); /* a cold start, as Python's */
    level->slots = k ? calls : NULL;
    level->held_mask = -1.0; /* the next step sizes it */
  }
}

/* more rows to pack than the QPs hold: the next capacity that holds them, as the Python
   package's row packer grows (qpik/active_rows.py); whether there is one */
static int qpik_grow(void* context) {
  QPIK_API(workspace)* ws = context;
  long g = ws->group;
  while (g < QPIK_GROUPS && qpik_capacities[g] < *ws->step.count) ++g;
  if (g == QPIK_GROUPS) return 0;
  *(double*)ws->step.capacity = (double)qpik_capacities[g];
  qpik_aim_levels(ws, g);
  return 1;
}

static int qpik_levels(QPIK_API(workspace) * ws) {
  long k, j, g;
  for (k = 0; k < QPIK_LEVELS; ++k) {
    const qpik_level_plan* p = &qpik_level_plans[k];
    qpik_level* level = &ws->levels[k];
    level->H = qpik_at(ws, p->H);
    level->g = qpik_at(ws, p->g);
    level->C = qpik_at(ws, p->C);
    level->l = qpik_at(ws, p->l);
    level->u = qpik_at(ws, p->u);
    level->r = p->r;
    level->Z = qpik_at(ws, p->Z);
    level->independent = qpik_at(ws, p->independent);
    level->mask = qpik_at(ws, p->mask);
    level->held = qpik_at(ws, p->held);
    level->compiled_g = qpik_at(ws, p->compiled_g);
    level->A = qpik_at(ws, p->A);
    level->b = qpik_at(ws, p->b);
    level->held_g = qpik_at(ws, p->held_g);
    level->kept = ws->kept + p->kept;
    level->m = p->m;
    level->rows = 0;
    for (g = 0; g < QPIK_GROUPS; ++g) {
      for (j = 0; j < p->slots; ++j) {
        long at = p->slot + g * p->slots + j;
        int flag = qpik_slot_setup(ws, &ws->slots[at], level, qpik_capacities[g], k ? j : 0);
        ws->calls[at] = &ws->slots[at].call;
        if (flag < 0) return flag;
      }
    }
  }
  qpik_aim_levels(ws, QPIK_GROUP);
  return 1;
}

QPIK_EXPORTED size_t QPIK_API(workspace_size)(void) { return sizeof(QPIK_API(workspace)); }

QPIK_EXPORTED int QPIK_API(init)(QPIK_API(workspace) * ws) {
  long i;
  if (!ws) return QPIK_INVALID_INPUT_STATUS;
  memset(ws, 0, sizeof(*ws));
  memcpy(ws->data, qpik_initial, sizeof(qpik_initial));
  for (i = 0; i < QPIK_NQ; ++i) ws->identity[i * QPIK_NQ + i] = 1.0;
  qpik_pointers(ws);
  qpik_obstacle_written(ws, -1); /* (every obstacle's pose as exported) */
  for (i = 0; i < QPIK_PARAMETERS; ++i) {
    ws->unset[i] = (unsigned char)qpik_parameters[i].unset;
    ws->unset_count += qpik_parameters[i].unset;
  }
  if (qpik_levels(ws) < 0) {
    QPIK_API(release)(ws);
    return QPIK_SOLVER_ERROR_STATUS;
  }
  ws->ready = 1;
  return QPIK_OK_STATUS;
}

QPIK_EXPORTED int QPIK_API(init_checked)(QPIK_API(workspace) * ws, size_t size) {
  if (!ws || size < sizeof(*ws)) return QPIK_INVALID_INPUT_STATUS;
  return QPIK_API(init)(ws);
}

QPIK_EXPORTED void QPIK_API(release)(QPIK_API(workspace) * ws) {
  long i;
  if (!ws) return;
  for (i = 0; i < QPIK_SLOTS; ++i) {
    free_daqp_ldp(&ws->slots[i].work);
    free_daqp_workspace(&ws->slots[i].work);
  }
  ws->ready = 0;
}

QPIK_EXPORTED int QPIK_API(set_parameter)(QPIK_API(workspace) * ws, const char* owner, const char* parameter,
                                         const double* value, int size) {
  long i;
  if (!ws || !owner || !parameter || !value) return QPIK_INVALID_INPUT_STATUS;
  for (i = 0; i < QPIK_PARAMETERS; ++i) {
    const qpik_parameter_plan* p = &qpik_parameters[i];
    if (strcmp(p->owner, owner) || strcmp(p->name, parameter)) continue;
    if (size != p->size || !qpik_valid(p, value)) return QPIK_INVALID_INPUT_STATUS;
    memcpy(ws->data + p->offset, value, (size_t)size * sizeof(double));
    qpik_obstacle_written(ws, p->offset);
    ws->unset_count -= ws->unset[i];
    ws->unset[i] = 0;
    return QPIK_OK_STATUS;
  }
  return QPIK_UNKNOWN_PARAMETER_STATUS;
}

QPIK_EXPORTED int QPIK_API(step)(QPIK_API(workspace) * ws, const double* q, double dt, double* qd) {
  qpik_step* s;
  int status;
  long i;
  if (!ws || !ws->ready || !q || !qd || !(dt > 0.0) || !isfinite(dt)) return QPIK_INVALID_INPUT_STATUS;
  if (ws->unset_count) return QPIK_INVALID_INPUT_STATUS; /* a task without a target yet */
  for (i = 0; i < QPIK_OBSTACLES; ++i)
    if (ws->obstacle_moved[i]) return QPIK_INVALID_INPUT_STATUS; /* a new pose, no twist after it */
  s = &ws->step;
  memcpy(ws->data + QPIK_Q_AT, q, QPIK_NQ * sizeof(double));
  s->dt[0] = dt;
  status = qpik_step_run(s);
  switch (status) {
    case QPIK_STEP_DONE:
      memcpy(qd, s->qd, QPIK_NQ * sizeof(double));
      return QPIK_OK_STATUS;
    case QPIK_STEP_NOT_FINITE:
      return QPIK_INVALID_INPUT_STATUS;
    case QPIK_STEP_EMPTY_BOX:
      return QPIK_INFEASIBLE_STATUS;
    case QPIK_STEP_SOLVE:
      return s->flag == -1 ? QPIK_INFEASIBLE_STATUS : QPIK_SOLVER_ERROR_STATUS;
    default:
      return QPIK_SOLVER_ERROR_STATUS;
  }
}
