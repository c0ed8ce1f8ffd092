//! A safe file name stem from a car's or an asset's name.

/// Letters, digits, `-` and `_` kept, everything else `_`: a name that
/// came from a server or a file (`../../etc/x`) cannot pick the folder.
pub fn file_stem(name: &str) -> String {
    name.chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                ch
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::file_stem;

    #[test]
    fn names_cannot_leave_the_folder() {
        assert_eq!(file_stem("default-car"), "default-car");
        assert_eq!(file_stem("../../etc/x"), "______etc_x");
        assert_eq!(file_stem("../a b"), "___a_b");
    }
}
