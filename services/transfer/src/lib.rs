//! dom-transfer (being written)
