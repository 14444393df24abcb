/* How an evaluation of a model went: shared by the core and every model behind it. */
#ifndef SR_STATUS_H
#define SR_STATUS_H

/* SR_COORDINATES: the state is at (within SR_COORDINATE_MARGIN of) a singularity of the
   model's coordinates, where its equations lose meaning before M becomes singular. */
typedef enum { SR_OK = 0, SR_SINGULAR = 1, SR_NONFINITE = 2, SR_COORDINATES = 3 } SR_ModelStatus;

#endif
