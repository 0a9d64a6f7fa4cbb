//! dom-actuation (work in progress).
