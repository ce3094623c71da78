//! softtouch's Foxglove view of a run, shared by the CLI (`softtouch run --live`, the MCAP
//! log's scene channels) and the Python binding (`simulate(..., live=...)`):
//!
//! - [`topics`]: the topics, their JSON Schemas and the scene rate;
//! - [`messages`]: the per-period JSON messages and when the scene is due;
//! - [`scene`]: the 3D scene (`/tf` and `/scene`) as the `foxglove` crate's typed messages;
//! - [`live`]: the topics served on a Foxglove WebSocket server, paced to wall-clock time.

pub mod live;
pub mod messages;
pub mod scene;
pub mod topics;

/// Why the view could not be built or served.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The pacing speed is not a positive finite number.
    #[error("{0} is not a positive finite number")]
    BadSpeed(f64),
    /// The WebSocket server or one of its channels could not be created.
    #[error("{0}")]
    Serve(String),
    /// The model cannot be drawn or a message cannot be encoded.
    #[error("{0}")]
    Model(String),
}
