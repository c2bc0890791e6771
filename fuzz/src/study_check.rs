//! The `study` fuzz target's property (a file of its own: it needs smqt-sim's `study` feature,
//! which the other targets' build leaves out; `tests/fuzz_regressions.rs` compiles it too).

/// Study text → `Study::from_str`: `Ok` or an error, never a panic; an accepted study has at
/// most `max_runs` runs, and its first and last runs' values and scenarios are computed without
/// a panic; an error message has no number of 40 digits or more. A `base` that is not
/// `builtin:NAME` is skipped (it would read a file of the machine).
pub fn study(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(table) = toml::from_str::<toml::Table>(text) else {
        let _ = smqt_sim::study::Study::from_str(text, "fuzz.toml");
        return;
    };
    let base = table
        .get("study")
        .and_then(|s| s.get("base"))
        .and_then(|b| b.as_str());
    if base.is_some_and(|b| !b.starts_with("builtin:")) {
        return;
    }
    match smqt_sim::study::Study::from_str(text, "fuzz.toml") {
        Ok(s) => {
            assert!(s.len() as u64 <= s.max_runs(), "{} runs", s.len());
            for i in [0, s.len().saturating_sub(1)] {
                let _ = s.values(i);
                let _ = s.scenario(i);
            }
        }
        Err(e) => {
            let m = e.to_string();
            let longest = m
                .split(|c: char| !c.is_ascii_digit())
                .map(str::len)
                .max()
                .unwrap_or(0);
            // the study's own part (the scenario's messages after "out of range" are not)
            let own = m.split(" is out of range").next().unwrap_or_default();
            // a run of digits the input itself holds (a key name `pa444…4ss`) is an echo of what
            // the user wrote, not a number printed in full
            let own_longest = own
                .split(|c: char| !c.is_ascii_digit())
                .filter(|run| !text.contains(run))
                .map(str::len)
                .max()
                .unwrap_or(0);
            assert!(own_longest < 40, "a {longest}-digit number: {m}");
        }
    }
}
