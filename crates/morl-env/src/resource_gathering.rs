//! MO-Gymnasium's `resource-gathering-v0`, ported exactly, with its exact model.
