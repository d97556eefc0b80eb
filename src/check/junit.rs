//! JUnit XML of the results ([`junit`]), for CI test reports.

use super::runner::{CaseResult, Outcome, tally};

/// Escape text for XML attributes and content; characters XML 1.0 forbids become U+FFFD.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\t' | '\n' | '\r' => o.push(ch),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => o.push('\u{FFFD}'),
            c => o.push(c),
        }
    }
    o
}

/// JUnit XML for the results: one `<testcase>` per case (`<failure>` with what changed and
/// the recording, `<error>` for a broken case), the summary in `<system-out>`.
pub fn junit(suite: &str, results: &[CaseResult]) -> String {
    let (_, failed, broken) = tally(results);
    let total: f64 = results.iter().map(|r| r.seconds).sum();
    let suite = xml_escape(suite);
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<testsuites name=\"{suite}\" tests=\"{}\" failures=\"{failed}\" errors=\"{broken}\" time=\"{total:.3}\">\n",
        results.len()
    ));
    s.push_str(&format!(
        "  <testsuite name=\"{suite}\" tests=\"{}\" failures=\"{failed}\" errors=\"{broken}\" skipped=\"0\" time=\"{total:.3}\">\n",
        results.len()
    ));
    for r in results {
        s.push_str(&format!(
            "    <testcase name=\"{}\" classname=\"bfa.check\" file=\"{}\" time=\"{:.3}\">\n",
            xml_escape(&r.name),
            xml_escape(&r.path.display().to_string()),
            r.seconds
        ));
        match &r.outcome {
            Outcome::Pass => {}
            Outcome::Fail(msgs) => {
                let mut body = msgs.join("\n");
                if let Some(rec) = &r.recording {
                    body.push_str(&format!("\nrecording: {}", rec.display()));
                }
                s.push_str(&format!(
                    "      <failure message=\"{}\" type=\"regression\">{}</failure>\n",
                    xml_escape(&msgs.join("; ")),
                    xml_escape(&body)
                ));
            }
            Outcome::Broken(m) => s.push_str(&format!(
                "      <error message=\"{}\" type=\"broken case\">{}</error>\n",
                xml_escape(m),
                xml_escape(m)
            )),
        }
        if let Some(o) = &r.observed {
            s.push_str(&format!(
                "      <system-out>{}</system-out>\n",
                xml_escape(&o.summary())
            ));
        }
        s.push_str("    </testcase>\n");
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_is_escaped() {
        assert_eq!(
            xml_escape("a<b & \"c\" 'd'>\u{1}"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;\u{FFFD}"
        );
    }
}
