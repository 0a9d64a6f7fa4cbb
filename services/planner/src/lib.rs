//! dom-planner (being written)
