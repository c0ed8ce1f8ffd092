//! report
use crate::{LabError, RunOptions};
use serde_json::Value;
/// All.
pub fn all(_opts: &RunOptions) -> Result<Value, LabError> {
    Ok(Value::Null)
}
/// Write.
pub fn write(_out: &std::path::Path) -> Result<Value, LabError> {
    Ok(Value::Null)
}
