//! A small XML reader, enough for URDF: elements, attributes (with the five predefined
//! entities and numeric character references), comments, processing instructions, a
//! DOCTYPE and CDATA sections (skipped, as is text). Every element keeps its line number for
//! error messages.

#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    /// 1-based line of the `<` that opens the element.
    pub line: usize,
}

impl Element {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// A syntax error: line and reason.
#[derive(Debug, PartialEq)]
pub struct XmlError {
    pub line: usize,
    pub message: String,
}

struct Reader<'a> {
    s: &'a [u8],
    pos: usize,
    line: usize,
}

impl Reader<'_> {
    fn err<T>(&self, message: impl Into<String>) -> Result<T, XmlError> {
        Err(XmlError {
            line: self.line,
            message: message.into(),
        })
    }

    fn starts(&self, p: &str) -> bool {
        self.s[self.pos..].starts_with(p.as_bytes())
    }

    fn bump(&mut self, n: usize) {
        for _ in 0..n {
            if self.pos < self.s.len() {
                if self.s[self.pos] == b'\n' {
                    self.line += 1;
                }
                self.pos += 1;
            }
        }
    }

    /// Skips past `end`, or fails with `what` if it never comes.
    fn skip_past(&mut self, end: &str, what: &str) -> Result<(), XmlError> {
        let line = self.line;
        while self.pos < self.s.len() {
            if self.starts(end) {
                self.bump(end.len());
                return Ok(());
            }
            self.bump(1);
        }
        Err(XmlError {
            line,
            message: format!("unterminated {what}"),
        })
    }

    fn skip_ws(&mut self) {
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_whitespace() {
            self.bump(1);
        }
    }

    fn name(&mut self) -> Result<String, XmlError> {
        let start = self.pos;
        while self.pos < self.s.len() {
            let c = self.s[self.pos];
            if c.is_ascii_whitespace() || matches!(c, b'=' | b'>' | b'/' | b'<' | b'"' | b'\'') {
                break;
            }
            self.bump(1);
        }
        if start == self.pos {
            return self.err("expected a name");
        }
        Ok(String::from_utf8_lossy(&self.s[start..self.pos]).into_owned())
    }

    /// Skips comments, processing instructions, DOCTYPE, CDATA and text up to the next tag.
    fn skip_misc(&mut self) -> Result<(), XmlError> {
        loop {
            while self.pos < self.s.len() && self.s[self.pos] != b'<' {
                self.bump(1);
            }
            if self.starts("<!--") {
                self.skip_past("-->", "comment")?;
            } else if self.starts("<?") {
                self.skip_past("?>", "processing instruction")?;
            } else if self.starts("<![CDATA[") {
                self.skip_past("]]>", "CDATA section")?;
            } else if self.starts("<!") {
                self.skip_past(">", "declaration")?;
            } else {
                return Ok(());
            }
        }
    }

    fn element(&mut self) -> Result<Element, XmlError> {
        let line = self.line;
        self.bump(1); // <
        let name = self.name()?;
        let mut attrs = Vec::new();
        loop {
            self.skip_ws();
            if self.starts("/>") {
                self.bump(2);
                return Ok(Element {
                    name,
                    attrs,
                    children: Vec::new(),
                    line,
                });
            }
            if self.starts(">") {
                self.bump(1);
                break;
            }
            if self.pos >= self.s.len() {
                return self.err(format!("unterminated tag <{name}>"));
            }
            let key = self.name()?;
            self.skip_ws();
            if !self.starts("=") {
                return self.err(format!("attribute `{key}` of <{name}> has no value"));
            }
            self.bump(1);
            self.skip_ws();
            let quote = match self.s.get(self.pos) {
                Some(&q @ (b'"' | b'\'')) => q,
                _ => {
                    return self.err(format!(
                        "attribute `{key}` of <{name}>: expected a quoted value"
                    ));
                }
            };
            self.bump(1);
            let start = self.pos;
            while self.pos < self.s.len() && self.s[self.pos] != quote {
                self.bump(1);
            }
            if self.pos >= self.s.len() {
                return self.err(format!("unterminated value of attribute `{key}`"));
            }
            let raw = String::from_utf8_lossy(&self.s[start..self.pos]).into_owned();
            self.bump(1);
            let value = unescape(&raw).map_err(|m| XmlError {
                line: self.line,
                message: m,
            })?;
            attrs.push((key, value));
        }
        let mut children = Vec::new();
        loop {
            self.skip_misc()?;
            if self.pos >= self.s.len() {
                return Err(XmlError {
                    line,
                    message: format!("element <{name}> is never closed"),
                });
            }
            if self.starts("</") {
                self.bump(2);
                let end = self.name()?;
                self.skip_ws();
                if !self.starts(">") {
                    return self.err(format!("malformed closing tag </{end}"));
                }
                self.bump(1);
                if end != name {
                    return self.err(format!(
                        "closing tag </{end}> does not match <{name}> of line {line}"
                    ));
                }
                return Ok(Element {
                    name,
                    attrs,
                    children,
                    line,
                });
            }
            children.push(self.element()?);
        }
    }
}

fn unescape(raw: &str) -> Result<String, String> {
    let mut out = String::with_capacity(raw.len());
    let mut rest = raw;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let tail = &rest[i + 1..];
        let end = tail
            .find(';')
            .ok_or_else(|| format!("unterminated entity in `{raw}`"))?;
        let ent = &tail[..end];
        let c = match ent {
            "amp" => '&',
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(h) = ent.strip_prefix("#x") {
                    u32::from_str_radix(h, 16).ok()
                } else if let Some(d) = ent.strip_prefix('#') {
                    d.parse().ok()
                } else {
                    None
                };
                code.and_then(char::from_u32)
                    .ok_or_else(|| format!("unknown entity `&{ent};`"))?
            }
        };
        out.push(c);
        rest = &tail[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// Parses a document and returns its root element.
pub fn parse(text: &str) -> Result<Element, XmlError> {
    let mut r = Reader {
        s: text.as_bytes(),
        pos: 0,
        line: 1,
    };
    r.skip_misc()?;
    if r.pos >= r.s.len() {
        return r.err("no root element");
    }
    let root = r.element()?;
    r.skip_misc()?;
    if r.pos < r.s.len() {
        return r.err("content after the root element");
    }
    Ok(root)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_elements_attributes_and_lines() {
        let doc = "<?xml version=\"1.0\"?>\n<!-- c -->\n<robot name='r &amp; s'>\n  <link name=\"a\"/>\n  <joint name=\"j\" type=\"fixed\">\n    <parent link=\"a\"/>text\n  </joint>\n</robot>\n";
        let root = parse(doc).unwrap();
        assert_eq!(root.name, "robot");
        assert_eq!(root.attr("name"), Some("r & s"));
        assert_eq!(root.line, 3);
        assert_eq!(root.children.len(), 2);
        assert_eq!(root.children[1].line, 5);
        assert_eq!(
            root.children[1].child("parent").unwrap().attr("link"),
            Some("a")
        );
    }

    #[test]
    fn reports_mismatched_tags_with_lines() {
        let err = parse("<robot>\n<link>\n</joint>\n</robot>").unwrap_err();
        assert_eq!(err.line, 3);
        assert!(err.message.contains("does not match"), "{}", err.message);
        let err = parse("<robot>\n<link name=\"a\">\n").unwrap_err();
        assert!(err.message.contains("never closed"), "{}", err.message);
    }
}
