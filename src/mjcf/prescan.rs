//! The XML text before MuJoCo parses it: attributes MuJoCo's XML reader cannot take at all.
//! MuJoCo 3.17.0 reports most bad attributes itself (a word for a number, too few or too many
//! numbers: "XML Error: bad format in attribute 'anchor'", naming the element and the line),
//! but an `anchor` of a `<connect>` that holds no number (`anchor=""` or white space only)
//! ends the whole process: an uncaught C++ exception (`std::bad_optional_access`), SIGABRT,
//! which no caller can catch. So the loader scans the file (and the files it includes) for
//! those first and refuses them as bad input, naming the file, the line, the element and the
//! attribute. Every attribute of every element of the bundled models was tried empty and as
//! white space (and the fuzz harness of `tests/fuzz.rs` tries more): only this one aborts.
//!
//! The scanner is not an XML parser: it finds start tags and their attributes, skips
//! comments, CDATA, declarations and processing instructions, and decodes character
//! references in values. A file it cannot follow is left to MuJoCo, which reports it.

use std::path::{Path, PathBuf};

use super::ModelError;

/// (element, attribute): the numeric attributes whose empty value aborts MuJoCo's reader,
/// with what the numbers are, for the message.
const GUARDED: [(&str, &str, &str); 1] = [(
    "connect",
    "anchor",
    "3 numbers, the grasp point in body1's frame",
)];

/// How deep `<include>` files may nest before the scan stops following them (MuJoCo itself
/// refuses a file included twice, so a cycle is its error).
const MAX_INCLUDE_DEPTH: usize = 16;

/// An attribute MuJoCo's XML reader would abort on (the detail of [`ModelError::Attribute`]).
#[derive(Debug, thiserror::Error)]
#[error(
    "{}line {line}: {element}: {attribute}=\"{value}\" holds no number; give {expected} \
     (MuJoCo's XML reader aborts the process on an empty one)",
    included.as_ref().map(|p| format!("in included file {}, ", p.display())).unwrap_or_default()
)]
pub struct BadAttribute {
    /// The included file the element is in, when it is not the model file itself.
    pub included: Option<PathBuf>,
    /// 1-based line of the element's start tag.
    pub line: usize,
    /// The element: `connect 'grasp2'`, or `connect #2` (the second one) without a name.
    pub element: String,
    /// The attribute.
    pub attribute: String,
    /// Its value, as written.
    pub value: String,
    /// What it must hold.
    pub expected: &'static str,
}

/// A start tag: its name, line and attributes (name, decoded value).
struct Tag {
    name: String,
    line: usize,
    attrs: Vec<(String, String)>,
}

/// Check the model file `path` (its bytes `text`) and the files it includes.
pub(super) fn check(path: &Path, text: &[u8]) -> Result<(), ModelError> {
    let dir = path.parent().unwrap_or(Path::new(""));
    check_file(path, dir, None, text, 0)
}

fn check_file(
    path: &Path,
    dir: &Path,
    included: Option<&Path>,
    text: &[u8],
    depth: usize,
) -> Result<(), ModelError> {
    let text = String::from_utf8_lossy(text);
    let mut counts: Vec<(String, usize)> = Vec::new();
    for tag in tags(&text) {
        let k = match counts.iter_mut().find(|(n, _)| *n == tag.name) {
            Some((_, k)) => {
                *k += 1;
                *k
            }
            None => {
                counts.push((tag.name.clone(), 1));
                1
            }
        };
        for (element, attribute, expected) in GUARDED {
            let Some((_, v)) = tag.attrs.iter().find(|(a, _)| a == attribute) else {
                continue;
            };
            if tag.name != element || v.split_whitespace().next().is_some() {
                continue;
            }
            let name = tag.attrs.iter().find(|(a, _)| a == "name");
            return Err(ModelError::Attribute {
                path: path.to_path_buf(),
                attribute: Box::new(BadAttribute {
                    included: included.map(Path::to_path_buf),
                    line: tag.line,
                    element: match name {
                        Some((_, n)) => format!("{element} '{n}'"),
                        None => format!("{element} #{k}"),
                    },
                    attribute: attribute.to_string(),
                    value: v.clone(),
                    expected,
                }),
            });
        }
        if tag.name == "include" && depth < MAX_INCLUDE_DEPTH {
            let Some((_, file)) = tag.attrs.iter().find(|(a, _)| a == "file") else {
                continue;
            };
            // MuJoCo resolves an include against the main model file's folder.
            let inc = dir.join(file);
            if let Ok(bytes) = std::fs::read(&inc) {
                check_file(path, dir, Some(&inc), &bytes, depth + 1)?;
            }
        }
    }
    Ok(())
}

/// The start tags of `t`, in order (the scan stops at the first tag it cannot follow).
fn tags(t: &str) -> Vec<Tag> {
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(k) = t[i..].find('<') {
        i += k;
        let rest = &t[i..];
        let skip_to = |end: &str| rest.find(end).map(|e| i + e + end.len());
        let next = if rest.starts_with("<!--") {
            skip_to("-->")
        } else if rest.starts_with("<![CDATA[") {
            skip_to("]]>")
        } else if rest.starts_with("<?") {
            skip_to("?>")
        } else if rest.starts_with("<!") || rest.starts_with("</") {
            skip_to(">")
        } else {
            let line = 1 + t[..i].bytes().filter(|&b| b == b'\n').count();
            start_tag(t, i, line).map(|(tag, end)| {
                out.push(tag);
                end
            })
        };
        match next {
            Some(n) => i = n,
            None => break,
        }
    }
    out
}

/// The start tag at byte `i` (a `<`) and where it ends, or `None` when it is cut or malformed.
fn start_tag(t: &str, i: usize, line: usize) -> Option<(Tag, usize)> {
    let b = t.as_bytes();
    let is_name = |c: u8| !c.is_ascii_whitespace() && !b"=/>\"'<".contains(&c);
    let name_end = |mut j: usize| {
        while j < b.len() && is_name(b[j]) {
            j += 1;
        }
        j
    };
    let skip_ws = |mut j: usize| {
        while j < b.len() && b[j].is_ascii_whitespace() {
            j += 1;
        }
        j
    };
    let mut j = name_end(i + 1);
    let name = t[i + 1..j].to_string();
    let mut attrs = Vec::new();
    loop {
        j = skip_ws(j);
        match b.get(j)? {
            b'>' => break,
            b'/' if b.get(j + 1) == Some(&b'>') => {
                j += 1;
                break;
            }
            _ => {}
        }
        let a0 = j;
        j = name_end(j);
        if j == a0 {
            return None;
        }
        let attr = t[a0..j].to_string();
        j = skip_ws(j);
        if b.get(j) != Some(&b'=') {
            return None;
        }
        j = skip_ws(j + 1);
        let q = *b.get(j).filter(|&&c| c == b'"' || c == b'\'')?;
        let v0 = j + 1;
        let v1 = v0 + t[v0..].find(q as char)?;
        attrs.push((attr, decode(&t[v0..v1])));
        j = v1 + 1;
    }
    Some((Tag { name, line, attrs }, j + 1))
}

/// `v` with XML's character references decoded (`&#32;`, `&#x20;`, `&amp;` ...), as the
/// XML reader hands it to MuJoCo; an unknown reference stays as written.
fn decode(v: &str) -> String {
    if !v.contains('&') {
        return v.to_string();
    }
    let mut out = String::new();
    let mut rest = v;
    while let Some(k) = rest.find('&') {
        out += &rest[..k];
        rest = &rest[k..];
        let Some(end) = rest.find(';') else { break };
        let r = &rest[1..end];
        let c = match r {
            "amp" => Some('&'),
            "lt" => Some('<'),
            "gt" => Some('>'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ => r
                .strip_prefix("#x")
                .or_else(|| r.strip_prefix("#X"))
                .and_then(|h| u32::from_str_radix(h, 16).ok())
                .or_else(|| r.strip_prefix('#').and_then(|d| d.parse().ok()))
                .and_then(char::from_u32),
        };
        match c {
            Some(c) => {
                out.push(c);
                rest = &rest[end + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out + rest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scanner_finds_tags_lines_and_decoded_values() {
        let t =
            "<a x='1'>\n<!-- <connect anchor=\"\"/> -->\n<b  y = \"&#32;&amp;\" z=\"2\"/>\n</a>";
        let tags = tags(t);
        let names: Vec<&str> = tags.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["a", "b"]);
        assert_eq!(tags[1].line, 3);
        assert_eq!(tags[1].attrs[0], ("y".to_string(), " &".to_string()));
        assert_eq!(decode("&#x41;&bogus;&"), "A&bogus;&");
    }

    #[test]
    fn an_empty_anchor_is_refused_and_a_numeric_one_is_not() {
        let p = Path::new("m.xml");
        let xml = |a: &str| {
            format!("<mujoco><equality><connect body1='b' anchor='{a}'/></equality></mujoco>")
        };
        for bad in ["", " ", "\t\n", "&#32;"] {
            let e = check(p, xml(bad).as_bytes()).expect_err(bad).to_string();
            assert!(e.starts_with("m.xml: line 1: connect #1: anchor="), "{e}");
        }
        for ok in ["0 0 0", "abc", "1 2"] {
            // (A word or a wrong count is MuJoCo's own error, which it reports.)
            assert!(check(p, xml(ok).as_bytes()).is_ok(), "{ok}");
        }
    }
}
