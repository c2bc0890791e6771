//! The `flight` target's property (feature `flight`: it needs smqt-mavlink).

/// Flight file text → parse + validate (`smqt fly`'s and `smqt fly --check`'s entry,
/// `Flight::from_toml_source`: the scenario compiled, every URL parsed, the key file read): `Ok`
/// or a located error, never a panic, and nothing sent (validation opens no socket). Relative
/// paths resolve against a directory that does not exist; an input naming an absolute path
/// (a quoted string starting with `/`) is skipped, to keep the fuzzer off the host's files.
pub fn flight(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if text.contains("\"/") || text.contains("'/") {
        return;
    }
    let base = std::path::Path::new("/nonexistent-smqt-fuzz-base");
    if let Err(d) = smqt_mavlink::flight::config::Flight::from_toml_source("fuzz.toml", text, base)
    {
        // every refusal says something
        assert!(!d.message.is_empty(), "an empty error for {text:?}");
    }
}
