/* FMU states: owned by the instance that handed them out, checked before
   use, and serialized with a header (magic, format version, size,
   checksum) so that a foreign or damaged buffer is rejected, not loaded. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "sr_core.h"

/* An FMU state: the data first, so that a state pointer is an SR_Data pointer. */
struct SR_StateNode {
    SR_Data data;
    struct SR_StateNode *next;
};

#define SR_STATE_MAGIC 0x53524653u /* "SFRS" */
#define SR_STATE_VERSION 2u   /* 2: SR_Data holds the importer's tolerance and which parameters it set */

typedef struct {
    uint32_t magic;
    uint32_t version;
    uint64_t payload_size;
    uint64_t checksum;      /* FNV-1a over the payload */
} StateHeader;

static const size_t SERIALIZED_SIZE = sizeof(StateHeader) + sizeof(SR_Data);

static uint64_t fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; i++) { h ^= p[i]; h *= 1099511628211ull; }
    return h;
}

void sr_free_all_fmu_states(SR_Instance *inst)
{
    while (inst->states) {
        struct SR_StateNode *next = inst->states->next;
        free(inst->states);
        inst->states = next;
    }
}

/* The link that points at state in the instance's list, or NULL with an
   Error logged when the state is not one of this instance's. */
static struct SR_StateNode **owned_link(SR_Instance *inst, const void *state)
{
    for (struct SR_StateNode **link = &inst->states; *link; link = &(*link)->next) {
        if ((const void *)*link == state) return link;
    }
    sr_error(&inst->log, "%p is not an FMU state of this instance (freed already, or from another "
             "instance); the call was ignored", state);
    return NULL;
}

static int owned(SR_Instance *inst, const void *state) { return owned_link(inst, state) != NULL; }

/* The state to write into: *state if it is one of ours (the standard lets
   GetFMUState overwrite a state), else a new one on the list. */
static struct SR_StateNode *state_to_fill(SR_Instance *inst, void *existing)
{
    if (existing) return owned(inst, existing) ? existing : NULL;
    struct SR_StateNode *n = malloc(sizeof(*n));
    if (!n) {
        sr_error(&inst->log, "out of memory");
        return NULL;
    }
    n->next = inst->states;
    inst->states = n;
    return n;
}

SR_Status sr_get_fmu_state(SR_Instance *inst, void **state)
{
    if (!state) return sr_error(&inst->log, "state pointer is NULL");
    struct SR_StateNode *n = state_to_fill(inst, *state);
    if (!n) return SR_STATUS_ERROR;
    memcpy(&n->data, &inst->d, sizeof(SR_Data));
    *state = n;
    return SR_STATUS_OK;
}

SR_Status sr_set_fmu_state(SR_Instance *inst, const void *state)
{
    if (!state) return sr_error(&inst->log, "state is NULL");
    if (!owned(inst, state)) return SR_STATUS_ERROR;
    const SR_Data *data = state;
    /* a deserialized state may come from an instance of the other interface type */
    const unsigned foreign = inst->interface_type == SR_CO_SIMULATION
        ? (SR_PHASE_EVENT | SR_PHASE_CONTINUOUS_TIME) : SR_PHASE_STEP;
    if (data->phase & foreign) {
        return sr_error(&inst->log, "the state was taken in %s, which a %s instance does not have; the call was ignored",
                        sr_phase_name(data->phase), sr_interface_name(inst->interface_type));
    }
    memcpy(&inst->d, data, sizeof(SR_Data));
    return SR_STATUS_OK;
}

SR_Status sr_free_fmu_state(SR_Instance *inst, void **state)
{
    if (!state || !*state) return SR_STATUS_OK;
    struct SR_StateNode **link = owned_link(inst, *state);
    if (!link) return SR_STATUS_ERROR;
    struct SR_StateNode *n = *link;
    *link = n->next;
    free(n);
    *state = NULL;
    return SR_STATUS_OK;
}

SR_Status sr_serialized_fmu_state_size(SR_Instance *inst, const void *state, size_t *size)
{
    if (!state || !size) return sr_error(&inst->log, "NULL state or size");
    *size = SERIALIZED_SIZE;
    return SR_STATUS_OK;
}

SR_Status sr_serialize_fmu_state(SR_Instance *inst, const void *state, unsigned char *buffer, size_t size)
{
    if (!state || !buffer) return sr_error(&inst->log, "NULL state or buffer");
    if (!owned(inst, state)) return SR_STATUS_ERROR;
    if (size < SERIALIZED_SIZE) {
        return sr_error(&inst->log, "buffer of %zu bytes is too small: expected %zu", size, SERIALIZED_SIZE);
    }
    StateHeader hd;
    hd.magic = SR_STATE_MAGIC;
    hd.version = SR_STATE_VERSION;
    hd.payload_size = sizeof(SR_Data);
    hd.checksum = fnv1a(state, sizeof(SR_Data));
    memcpy(buffer, &hd, sizeof(hd));
    memcpy(buffer + sizeof(hd), state, sizeof(SR_Data));
    return SR_STATUS_OK;
}

SR_Status sr_deserialize_fmu_state(SR_Instance *inst, const unsigned char *buffer, size_t size, void **state)
{
    if (!buffer || !state) return sr_error(&inst->log, "NULL buffer or state");
    if (size != SERIALIZED_SIZE) {
        return sr_error(&inst->log, "buffer of %zu bytes rejected: expected %zu bytes", size, SERIALIZED_SIZE);
    }
    StateHeader hd;
    memcpy(&hd, buffer, sizeof(hd));
    if (hd.magic != SR_STATE_MAGIC || hd.version != SR_STATE_VERSION || hd.payload_size != sizeof(SR_Data)) {
        return sr_error(&inst->log, "not a " SR_MODEL_IDENTIFIER " state of format version %u (magic 0x%08x, version %u)",
                        SR_STATE_VERSION, (unsigned)hd.magic, (unsigned)hd.version);
    }
    if (fnv1a(buffer + sizeof(hd), sizeof(SR_Data)) != hd.checksum) {
        return sr_error(&inst->log, "checksum mismatch: the buffer is corrupted");
    }
    struct SR_StateNode *n = state_to_fill(inst, *state);
    if (!n) return SR_STATUS_ERROR;
    memcpy(&n->data, buffer + sizeof(hd), sizeof(SR_Data));
    *state = n;
    return SR_STATUS_OK;
}
