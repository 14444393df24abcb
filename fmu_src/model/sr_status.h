/* How an evaluation of a model went: shared by the core and every model behind it. */
#ifndef SR_STATUS_H
#define SR_STATUS_H

/* SR_COORDINATES: the state is at (within SR_COORDINATE_MARGIN of) a singularity of the
   model's coordinates, where its equations lose meaning before M becomes singular. */
/* The Coulomb floor's: SR_BELOW_FLOOR, a start state with the hull in the floor (Y < R_s);
   SR_IMPACT, a landing whose impulse cannot be found (the friction cone admits none that
   stops the contact point's fall). */
typedef enum {
    SR_OK = 0, SR_SINGULAR = 1, SR_NONFINITE = 2, SR_COORDINATES = 3, SR_BELOW_FLOOR = 4, SR_IMPACT = 5
} SR_ModelStatus;

#endif
