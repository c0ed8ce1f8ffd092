//! scaling
use crate::{LabError, RunOptions};
use serde_json::Value;
/// Runs the experiment.
pub fn run(_opts: &RunOptions) -> Result<Value, LabError> {
    Ok(Value::Null)
}
