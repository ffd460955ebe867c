/* quadjoule C API for re-planning in flight (docs/replan.md): the least-energy planner on a worker thread
 * of its own beside the flight loop. A flight stack requests a re-plan from its measurement, polls for it
 * without blocking, and switches its qj_controller to the new plan at the switch time it asked for. Needs
 * the planner (IPOPT): link quadjoule::capi_replan. All quantities SI. */
#ifndef QUADJOULE_REPLAN_C_H
#define QUADJOULE_REPLAN_C_H

#include <stddef.h>

#include "quadjoule/capi/quadjoule_c.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct qj_replanner qj_replanner;

typedef enum {
  QJ_REPLAN_IDLE = 0,     /* nothing requested, or the last result was taken */
  QJ_REPLAN_STARTED = 1,  /* qj_replanner_request: the solve runs on the worker thread */
  QJ_REPLAN_SOLVING = 2,  /* qj_replanner_poll: not done yet */
  QJ_REPLAN_READY = 3,    /* qj_replanner_poll: a new plan waits for qj_replanner_switch */
  QJ_REPLAN_BUSY = -1,    /* qj_replanner_request: a solve is in progress or a plan waits */
  QJ_REPLAN_FAILED = -2,  /* qj_replanner_poll: the solve failed (reason in `error`); the current plan stands */
  QJ_REPLAN_ERROR = -3    /* bad argument or request (reason in `error`) */
} qj_replan_status;

/* A re-planner for the plan in `plan_dir` (the one the flight's qj_controller flies), the mission file
 * `mission_yaml` (NULL: the plan's own start and goal, no waypoints) and the parameters file
 * `params_yaml` (NULL: the parameters the plan records, as for qj_controller_create; a file given must
 * equal them). NULL on failure with a one-line reason in `error`. */
qj_replanner* qj_replanner_create(const char* plan_dir, const char* mission_yaml, const char* params_yaml, char* error,
                                  size_t error_size);
/* Starts a re-plan and returns at once: from measurement `m` taken at `tau` on the current plan's clock
 * [s], for a new plan that starts at `tau_switch` > tau on that clock, in the steady wind `wind` [m/s]
 * (NULL: the current plan's). QJ_REPLAN_STARTED, QJ_REPLAN_BUSY or QJ_REPLAN_ERROR. */
int qj_replanner_request(qj_replanner* r, const qj_measurement* m, double tau, double tau_switch, const double wind[3],
                         char* error, size_t error_size);
/* Never blocks: QJ_REPLAN_IDLE, QJ_REPLAN_SOLVING, QJ_REPLAN_READY or QJ_REPLAN_FAILED. `solve_seconds`
 * (may be NULL) gets the solve's wall time once it is done. */
int qj_replanner_poll(qj_replanner* r, double* solve_seconds, char* error, size_t error_size);
/* Hands the ready plan to controller `c`: it tracks the plan's first point at its next step, which should
 * be the switch time asked for. From then on the current plan's clock is the new plan's (0 at the switch).
 * Allocates. 0 on success; -1 when no plan is ready, the controller is recovering, or its sample time
 * differs from the re-planner's. */
int qj_replanner_switch(qj_replanner* r, qj_controller* c);
/* Duration of the current plan [s]. */
double qj_replanner_plan_duration(const qj_replanner* r);
/* Stops a solve in progress (within one IPOPT iteration) and frees everything. */
void qj_replanner_destroy(qj_replanner* r);

#ifdef __cplusplus
}
#endif

#endif /* QUADJOULE_REPLAN_C_H */
