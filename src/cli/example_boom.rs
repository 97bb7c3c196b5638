//! `boomplan example-boom`: print the embedded default boom, annotated.

/// Print the annotated default boom file to stdout.
pub fn run() -> crate::Result<()> {
    super::say(crate::config::annotated_example());
    Ok(())
}
