//! dom-sim (being written)
