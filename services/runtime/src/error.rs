//! Errors of the runtime.

/// Opening sessions, declaring entities, publishing.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("zenoh: {0}")]
    Zenoh(#[source] zenoh::Error),
    #[error("cannot read zenoh config {path}: {source}")]
    Config {
        path: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("zenoh config key `{key}` = {value}: {source}")]
    ConfigKey {
        key: &'static str,
        value: String,
        #[source]
        source: zenoh::Error,
    },
    #[error(transparent)]
    Key(#[from] dom_proto::keys::KeyError),
    /// A message we were about to send fails its own validation: it is not sent.
    #[error("refusing to send {schema}: {invalid}")]
    InvalidOutgoing {
        schema: &'static str,
        invalid: dom_proto::wire::Invalid,
    },
}

impl RuntimeError {
    pub(crate) fn zenoh(e: zenoh::Error) -> RuntimeError {
        RuntimeError::Zenoh(e)
    }
}

/// A query to another service that did not give a usable answer.
#[derive(Debug, thiserror::Error)]
pub enum QueryError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("no reply on {key} within {timeout_ms} ms (is the service running?)")]
    NoReply { key: String, timeout_ms: u64 },
    #[error("reply on {key} does not decode: {source}")]
    Decode {
        key: String,
        #[source]
        source: dom_proto::wire::DecodeError,
    },
    #[error("{key} answered with an error ({kind}): {message}")]
    Remote {
        key: String,
        kind: dom_proto::msg::RpcFailureKind,
        message: String,
    },
}

/// Why a service stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// The service cannot start with this configuration (e.g. a scenario without an object
    /// for perception).
    #[error("{service} cannot start: {source}")]
    Setup {
        service: dom_proto::keys::Service,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The service failed while running.
    #[error("{service} failed: {source}")]
    Failed {
        service: dom_proto::keys::Service,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl ServeError {
    /// The service cannot go on (e.g. the simulation diverged).
    pub fn failed(
        service: dom_proto::keys::Service,
        e: impl std::error::Error + Send + Sync + 'static,
    ) -> ServeError {
        ServeError::Failed {
            service,
            source: Box::new(e),
        }
    }
    pub fn setup(
        service: dom_proto::keys::Service,
        e: impl std::error::Error + Send + Sync + 'static,
    ) -> ServeError {
        ServeError::Setup {
            service,
            source: Box::new(e),
        }
    }
}
