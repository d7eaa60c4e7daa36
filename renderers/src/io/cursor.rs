//! A byte cursor shared by the loaders: text lines and tokens with line numbers, and
//! big-endian binary reads with truncation checks.

use crate::mesh::MeshError;

pub(crate) struct Cursor<'a> {
    pub raw: &'a [u8],
    pub pos: usize,
    pub file: &'a str,
    /// Binary payloads: positions are reported as byte offsets only.
    pub binary: bool,
}

fn shorten(s: &str) -> String {
    let s = s.trim();
    if s.chars().count() > 40 {
        format!("{}...", s.chars().take(40).collect::<String>())
    } else {
        s.to_string()
    }
}

impl<'a> Cursor<'a> {
    pub fn new(raw: &'a [u8], file: &'a str) -> Self {
        Cursor {
            raw,
            pos: 0,
            file,
            binary: false,
        }
    }

    /// "line L (byte B)" in text, "byte B" once the file is known to be binary.
    pub fn at(&self, offset: usize) -> String {
        if self.binary {
            format!("byte {offset}")
        } else {
            let line = self.raw[..offset.min(self.raw.len())]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            format!("line {line} (byte {offset})")
        }
    }

    pub fn syntax(
        &self,
        offset: usize,
        expected: impl Into<String>,
        found: &str,
        fix: &str,
    ) -> MeshError {
        MeshError::Syntax {
            file: self.file.into(),
            at: self.at(offset),
            expected: expected.into(),
            found: shorten(found),
            fix: fix.into(),
        }
    }

    pub fn eof(&self) -> bool {
        self.pos >= self.raw.len()
    }

    /// The next line (without the line break) and its start offset; `None` at the end.
    pub fn line(&mut self) -> Option<(usize, String)> {
        if self.eof() {
            return None;
        }
        let start = self.pos;
        let end = self.raw[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(self.raw.len(), |i| start + i);
        self.pos = if end < self.raw.len() { end + 1 } else { end };
        let s = String::from_utf8_lossy(&self.raw[start..end]);
        Some((start, s.trim_end_matches('\r').to_string()))
    }

    /// The next line with something other than white space.
    pub fn nonempty_line(&mut self) -> Option<(usize, String)> {
        loop {
            let (o, s) = self.line()?;
            if !s.trim().is_empty() {
                return Some((o, s));
            }
        }
    }

    /// The next white-space separated token and its offset.
    pub fn word(&mut self) -> Option<(usize, &'a str)> {
        let raw = self.raw;
        while self.pos < raw.len() && raw[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if self.pos >= raw.len() {
            return None;
        }
        let start = self.pos;
        while self.pos < raw.len() && !raw[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        Some((
            start,
            std::str::from_utf8(&raw[start..self.pos]).unwrap_or("<non-UTF-8 bytes>"),
        ))
    }

    /// `n` raw bytes for `what`, or a truncation error.
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], MeshError> {
        if self.raw.len() - self.pos.min(self.raw.len()) < n {
            return Err(MeshError::Truncated {
                file: self.file.into(),
                what: what.into(),
                offset: self.pos as u64,
                needed: n as u64,
                len: self.raw.len() as u64,
            });
        }
        let s = &self.raw[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    pub fn be_i32(&mut self, what: &str) -> Result<i32, MeshError> {
        let b = self.take(4, what)?;
        Ok(i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub fn be_f32s(&mut self, n: usize, what: &str) -> Result<Vec<f32>, MeshError> {
        let b = self.take(4 * n, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_be_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    pub fn be_i32s(&mut self, n: usize, what: &str) -> Result<Vec<i32>, MeshError> {
        let b = self.take(4 * n, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| i32::from_be_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}
