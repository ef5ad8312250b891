//! MO-Gymnasium's `four-room-v0`, ported exactly, with its exact model.
