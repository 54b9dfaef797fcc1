//! The key space: `softrod/v1/<server>/<endpoint>` (table in `docs/protocol.md`).

/// Prefix of every key; the `v1` is bumped with [`crate::frame::FRAME_VERSION`] on breaking changes.
pub const KEY_ROOT: &str = "softrod/v1";
/// Server name used when `--name` is not given.
pub const DEFAULT_SERVER_NAME: &str = "default";

/// One queryable of the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Endpoint {
    /// List tasks with their default configs (JSON).
    Tasks,
    /// Make a batch (JSON).
    Make,
    /// Reset a batch (binary frame).
    Reset,
    /// Step a batch (binary frame).
    Step,
    /// Close a batch (JSON).
    Close,
    /// Server statistics (JSON).
    Info,
}

impl Endpoint {
    /// Every endpoint, in documentation order.
    pub const ALL: [Endpoint; 6] = [
        Self::Tasks,
        Self::Make,
        Self::Reset,
        Self::Step,
        Self::Close,
        Self::Info,
    ];

    /// The last segment of the endpoint's key.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tasks => "tasks",
            Self::Make => "make",
            Self::Reset => "reset",
            Self::Step => "step",
            Self::Close => "close",
            Self::Info => "info",
        }
    }

    /// The full key of this endpoint on server `server`.
    pub fn key(self, server: &str) -> String {
        format!("{KEY_ROOT}/{server}/{}", self.name())
    }
}

/// Checks a server name: one non-empty key chunk of `[A-Za-z0-9_.-]`, at most 64 characters
/// (no `/`, and none of Zenoh's wildcard or reserved characters `* $ ? #`).
pub fn validate_server_name(name: &str) -> Result<(), String> {
    const MAX_NAME_LEN: usize = 64;
    if name.is_empty() || name.len() > MAX_NAME_LEN {
        return Err(format!(
            "server name {name:?} must have 1 to {MAX_NAME_LEN} characters"
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || "_.-".contains(*c)))
    {
        return Err(format!(
            "server name {name:?} contains {c:?}; allowed: letters, digits, _ . -"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_versioned_and_named() {
        assert_eq!(Endpoint::Step.key("lab-1"), "softrod/v1/lab-1/step");
        let names: Vec<_> = Endpoint::ALL.iter().map(|e| e.name()).collect();
        assert_eq!(names, ["tasks", "make", "reset", "step", "close", "info"]);
    }

    #[test]
    fn server_names_checked() {
        assert!(validate_server_name("default").is_ok());
        assert!(validate_server_name("a.b_c-1").is_ok());
        for bad in ["", "a/b", "a*", "$x", "x?y", "x#"] {
            assert!(validate_server_name(bad).is_err(), "{bad}");
        }
        assert!(validate_server_name(&"x".repeat(65)).is_err());
    }
}
