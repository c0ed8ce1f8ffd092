//! The lab's error type.

use std::path::PathBuf;

/// Why an experiment could not run.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The mesh could not be loaded.
    #[error(transparent)]
    Mesh(#[from] crumple_shared::mesh::MeshError),
    /// The car file (description, `.vehicle` file, mesh) was refused.
    #[error(transparent)]
    Asset(#[from] crumple_shared::asset::AssetError),
    /// A world, car or scene could not be set up.
    #[error(transparent)]
    World(#[from] crumple_shared::world::WorldError),
    /// Skin weights or a skinned mesh could not be built.
    #[error(transparent)]
    Skin(#[from] crumple_shared::skin::SkinError),
    /// A glTF export was refused.
    #[error(transparent)]
    Export(#[from] crumple_shared::export::ExportError),
    /// A car file is missing or unusable (e.g. the car cache was not fetched).
    #[error("{path}: {reason}")]
    Frame {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Drawing a chart failed.
    #[error("chart {path}: {reason}")]
    Chart {
        /// The chart file.
        path: PathBuf,
        /// What the backend said.
        reason: String,
    },
    /// A JSON summary could not be read or written.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// An experiment produced nothing to summarise.
    #[error("{0}")]
    Empty(String),
    /// Runs of an experiment that must agree (the same simulation stepped
    /// twice) did not.
    #[error("runs disagree: {0}")]
    Inconsistent(String),
}

impl LabError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}
