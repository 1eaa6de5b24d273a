/* stair -- a counter that steps up by one at every integer time (time events), plus a count of
 * completedIntegratorStep calls that can ask for step events (ME). */
#ifndef MODEL_H
#define MODEL_H

#define TM_MODEL_NAME "stair"
#define TM_TOKEN "{5b0f3c1e-7a21-4d0e-9b61-0bba11000002}"
#define TM_NX 0
#define TM_NZ 0

enum { VR_TIME = 0, VR_COUNTER = 1, VR_STEPS = 2, VR_EVENT_EVERY = 3, VR_STEP_EVENTS = 4 };

typedef struct {
    int32_t counter, steps, event_every, step_events;
    double next_tick;  /* the next integer time, once the first event update has set it */
    bool ticks_set;
    bool step_event_pending; /* completedIntegratorStep asked for an event */
} ModelData;

#endif
