//! JSON Schemas of the recorded channels: the dom message types' are generated from their Rust
//! types in [`dom_proto::schema`] (in their Foxglove form), Foxglove's well-known ones are in
//! [`crate::foxglove`]. The checkers are dom-proto's: [`foxglove_refusal`] holds a schema to
//! the rules of Foxglove's `parseJsonSchema`, [`conforms`] a message to its schema.

pub use dom_proto::schema::{conforms, foxglove_refusal};
