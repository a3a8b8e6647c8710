//! What a node's logic hands back to its shell for each event: messages to publish, lines to
//! log, and the reply of a service request.

use ros2_client::ros2::LogLevel;

/// The outputs of one event: publish `P`s, log, and (for a service request) reply `R`.
#[derive(Debug)]
pub struct Outputs<P, R> {
    /// Messages to publish, in order.
    pub publish: Vec<P>,
    /// Lines to log (to `tracing` and `/rosout`), in order.
    pub log: Vec<(LogLevel, String)>,
    /// The reply, when the event was a service request.
    pub reply: Option<R>,
}

impl<P, R> Default for Outputs<P, R> {
    fn default() -> Self {
        Self {
            publish: Vec::new(),
            log: Vec::new(),
            reply: None,
        }
    }
}

impl<P, R> Outputs<P, R> {
    /// Adds a message to publish.
    pub fn publish(&mut self, p: P) {
        self.publish.push(p);
    }

    /// Adds a line to log.
    pub fn log(&mut self, level: LogLevel, line: impl Into<String>) {
        self.log.push((level, line.into()));
    }
}
