//! dom-target (being written)
