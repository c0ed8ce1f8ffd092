//! stability
use serde_json::Value;
use crate::{LabError, RunOptions};
/// Runs the experiment.
pub fn run(_opts: &RunOptions) -> Result<Value, LabError> { Ok(Value::Null) }
