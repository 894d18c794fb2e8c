//! Math-notation strings for doc comments: `−0.05·sin(θ1 + θ2) − 0.1·sin(θ1)`.
//!
//! Display names of the variables, `·` for products, superscripts for integer powers, `a/b` for
//! quotients, `−` (U+2212) for minus, the fewest parentheses that keep the meaning, and the
//! same term order as the emitted code (positive terms, then subtracted ones, then the
//! constant). Shared subexpressions are written out at every use, so a string can be much
//! larger than its DAG: use [`Graph::display_bounded`] where that matters.
//!
//! The rendering recurses, so it stops at [`MAX_DEPTH`] nested operations (far beyond any
//! formula worth reading) instead of overflowing the stack: `display` then gives `…` and
//! `display_bounded` gives `None`.

use super::expr::{Graph, Node, NodeId, val};

/// Nesting depth at which a string is given up.
pub(super) const MAX_DEPTH: usize = 256;

/// Binding strength, weakest first (as in `emit`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Add,
    Mul,
    Unary,
    Atom,
}

struct Text {
    s: String,
    prec: Prec,
}

impl Text {
    fn at(self, min: Prec) -> String {
        if self.prec < min {
            format!("({})", self.s)
        } else {
            self.s
        }
    }
}

fn number(x: f64) -> String {
    if x < 0.0 {
        format!("−{}", -x)
    } else {
        format!("{x}")
    }
}

fn superscript(n: u32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    // `to_digit(10)` of a decimal digit is below 10, so the index is in bounds.
    n.to_string()
        .chars()
        .filter_map(|c| c.to_digit(10))
        .map(|d| DIGITS[d as usize])
        .collect()
}

impl Graph {
    /// Math-notation string of `e`, e.g. `−0.05·sin(θ1 + θ2) − 0.1·sin(θ1)`; `…` for an
    /// expression nested deeper than [`MAX_DEPTH`].
    pub fn display(&self, e: NodeId) -> String {
        self.text(e, usize::MAX, 0)
            .map_or_else(|| "…".to_owned(), |t| t.s)
    }

    /// Like [`Graph::display`], or `None` if the string would be longer than `max_len` bytes
    /// (stops early, so it is cheap on huge expressions) or nested deeper than [`MAX_DEPTH`].
    pub fn display_bounded(&self, e: NodeId, max_len: usize) -> Option<String> {
        self.text(e, max_len, 0).map(|t| t.s)
    }

    /// `None` if longer than `max` or deeper than `MAX_DEPTH` (`depth` is that of `id`).
    fn text(&self, id: NodeId, max: usize, depth: usize) -> Option<Text> {
        if depth > MAX_DEPTH {
            return None;
        }
        let d = depth + 1;
        let t = match self.node(id) {
            Node::Hold(a) => return self.text(*a, max, depth),
            Node::Const(c) => {
                let c = val(*c);
                Text {
                    s: number(c),
                    prec: if c < 0.0 { Prec::Unary } else { Prec::Atom },
                }
            }
            Node::Var(i) => Text {
                s: self.vars[*i as usize].display.clone(), // `vars[i]` exists: see `Graph::vars`
                prec: Prec::Atom,
            },
            Node::Add(c, ts) => {
                let mut pos = Vec::new();
                let mut neg = Vec::new();
                for &t in ts.iter() {
                    match self.node(t) {
                        Node::Mul(k, fs) if val(*k) < 0.0 => {
                            neg.push(self.product_text(-val(*k), fs, max, d)?.at(Prec::Mul))
                        }
                        _ => pos.push(self.text(t, max, d)?.at(Prec::Mul)),
                    }
                }
                let c = val(*c);
                if c > 0.0 {
                    pos.push(number(c));
                } else if c < 0.0 {
                    neg.push(number(-c));
                }
                let mut s = String::new();
                for (i, (minus, t)) in pos
                    .iter()
                    .map(|t| (false, t))
                    .chain(neg.iter().map(|t| (true, t)))
                    .enumerate()
                {
                    s.push_str(match (i, minus) {
                        (0, false) => "",
                        (0, true) => "−",
                        (_, false) => " + ",
                        (_, true) => " − ",
                    });
                    s.push_str(t);
                }
                Text { s, prec: Prec::Add }
            }
            Node::Mul(k, fs) => self.product_text(val(*k), fs, max, depth)?,
            Node::Powi(b, n) => {
                let base = self.text(*b, max, d)?.at(Prec::Atom);
                let p = format!("{base}{}", superscript(n.unsigned_abs()));
                if *n > 0 {
                    Text {
                        s: p,
                        prec: Prec::Atom,
                    }
                } else {
                    Text {
                        s: format!("1/{p}"),
                        prec: Prec::Mul,
                    }
                }
            }
            Node::Sin(a) => Text {
                s: format!("sin({})", self.text(*a, max, d)?.s),
                prec: Prec::Atom,
            },
            Node::Cos(a) => Text {
                s: format!("cos({})", self.text(*a, max, d)?.s),
                prec: Prec::Atom,
            },
            Node::Sqrt(a) => Text {
                s: format!("√({})", self.text(*a, max, d)?.s),
                prec: Prec::Atom,
            },
            Node::Atan2([y, x]) => Text {
                s: format!(
                    "atan2({}, {})",
                    self.text(*y, max, d)?.s,
                    self.text(*x, max, d)?.s
                ),
                prec: Prec::Atom,
            },
        };
        (t.s.len() <= max).then_some(t)
    }

    /// `k·f1·f2/(g1·g2)` for `k · Π fs` (the factors with negative powers go below the line).
    fn product_text(&self, k: f64, fs: &[NodeId], max: usize, depth: usize) -> Option<Text> {
        let d = depth + 1;
        let mut num = Vec::new();
        let mut den = Vec::new();
        if k.abs() != 1.0 {
            num.push(Text {
                s: number(k.abs()),
                prec: Prec::Atom,
            });
        }
        for &f in fs {
            match self.node(f) {
                Node::Powi(b, n) if *n < 0 => {
                    let base = self.text(*b, max, d)?;
                    den.push(match n {
                        -1 => base,
                        _ => Text {
                            s: format!("{}{}", base.at(Prec::Atom), superscript(n.unsigned_abs())),
                            prec: Prec::Atom,
                        },
                    });
                }
                _ => num.push(self.text(f, max, d)?),
            }
        }
        let mut prec = match (&num[..], den.is_empty()) {
            ([only], true) => only.prec,
            _ => Prec::Mul,
        };
        let mut s = if num.is_empty() {
            "1".to_owned()
        } else {
            num.into_iter()
                .map(|t| t.at(Prec::Mul))
                .collect::<Vec<_>>()
                .join("·")
        };
        if !den.is_empty() {
            let d = match <[Text; 1]>::try_from(den) {
                Ok([only]) => only.at(Prec::Atom),
                Err(den) => format!(
                    "({})",
                    den.into_iter()
                        .map(|t| t.at(Prec::Mul))
                        .collect::<Vec<_>>()
                        .join("·")
                ),
            };
            s = format!("{s}/{d}");
        }
        if k < 0.0 {
            s = format!("−{s}");
            prec = if prec == Prec::Atom {
                Prec::Unary
            } else {
                Prec::Mul
            };
        }
        Some(Text { s, prec })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_link_strings() {
        let mut g = Graph::new();
        let th1 = g.var("th1", "θ1", Some("1"));
        let th2 = g.var("th2", "θ2", Some("2"));
        let dth1 = g.var("dth1", "θ̇1", Some("1"));
        let dth2 = g.var("dth2", "θ̇2", Some("2"));
        let l1 = g.var("l1", "l1", None);
        let lg2 = g.var("lg2", "l_G2", None);
        let a = g.add(th1, th2);
        let s12 = g.sin(a);
        let s1 = g.sin(th1);
        let t1 = g.scale(-0.05, s12);
        let t2 = g.scale(0.1, s1);
        let e = g.sub(t1, t2);
        assert_eq!(g.display(e), "−0.05·sin(θ1 + θ2) − 0.1·sin(θ1)");
        let ls = g.mul(l1, s1);
        let e = g.neg(ls);
        assert_eq!(g.display(e), "−l1·sin(θ1)");
        // K12 = ∂/∂t of −l_G2·sin(θ1 + θ2), i.e. −l_G2·(θ̇1 + θ̇2)·cos(θ1 + θ2).
        let x = g.mul(lg2, s12);
        let x = g.neg(x);
        let k12 = g.time_derivative(x, &[(th1, dth1), (th2, dth2)]);
        // Forward-mode time derivative: the paper's eq. (33) form, with its dot restored.
        assert_eq!(g.display(k12), "−l_G2·(θ̇1 + θ̇2)·cos(θ1 + θ2)");
    }

    #[test]
    fn operators_and_parentheses() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let xy = g.add(x, y);
        let x2 = g.powi(x, 2);
        let one = g.one;
        let den = g.add(one, x2);
        let q = g.div(y, den);
        assert_eq!(g.display(q), "y/(x² + 1)");
        let sq = g.powi(xy, 2);
        assert_eq!(g.display(sq), "(x + y)²");
        let d = g.sub(x, y);
        let m = g.mul(d, y);
        assert_eq!(g.display(m), "y·(x − y)");
        let r = g.sqrt(den);
        let a = g.atan2(y, r);
        assert_eq!(g.display(a), "atan2(y, √(x² + 1))");
        let inv = g.powi(xy, -3);
        assert_eq!(g.display(inv), "1/(x + y)³");
        let p = g.mul(x, y);
        let q = g.div(g.one, p);
        assert_eq!(g.display(q), "1/(x·y)");
        let n = g.neg(d);
        assert_eq!(g.display(n), "y − x");
        let k = g.constant(-1.5);
        let e = g.add(x, k);
        assert_eq!(g.display(e), "x − 1.5");
        assert_eq!(g.display_bounded(e, 3), None);
        assert_eq!(g.display_bounded(e, 20).as_deref(), Some("x − 1.5"));
    }
}
