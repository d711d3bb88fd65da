//! The PNG backend with combining marks placed over their letter. plotters' bitmap text
//! (ab_glyph) starts every glyph's ink at the pen, ignoring its side bearing, so a zero-advance
//! combining mark such as the dot of γ̇ (U+0307) lands after its letter instead of over it.
//! This backend draws the text without the marks and then each mark's spacing form centred on
//! the letter before it. Rotated text (the y axis label) is drawn as plotters draws it; the
//! figures put γ̇ on horizontal text only. The SVG backend needs none of this: the viewer lays
//! the text out.

use plotters::backend::{BitMapBackend, DrawingBackend};
use plotters_backend::text_anchor::HPos;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontTransform,
};

/// Combining marks and the spacing forms drawn for them.
const MARKS: [(char, &str); 1] = [('\u{307}', "\u{2d9}")];

pub struct Bitmap<'a>(pub BitMapBackend<'a>);

/// `text` without its combining marks, and for each mark (its spacing form, the byte length
/// of the text up to and including the letter it sits on, that letter).
fn split_marks(text: &str) -> (String, Vec<(&'static str, usize, char)>) {
    let mut base = String::new();
    let mut marks = Vec::new();
    let mut prev = None;
    for c in text.chars() {
        match (MARKS.iter().find(|m| m.0 == c), prev) {
            (Some(&(_, spacing)), Some(letter)) => marks.push((spacing, base.len(), letter)),
            _ => {
                base.push(c);
                prev = Some(c);
            }
        }
    }
    (base, marks)
}

impl DrawingBackend for Bitmap<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(a, b, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, s)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let (base, marks) = split_marks(text);
        if marks.is_empty() || !matches!(style.transform(), FontTransform::None) {
            return self.0.draw_text(text, style, pos);
        }
        self.0.draw_text(&base, style, pos)?;
        let width = |s: &str| self.0.estimate_text_size(s, style).map(|w| w.0 as i32);
        // Where the text's anchor puts its left edge, and where each mark's anchor goes so
        // that the mark is centred on its letter.
        let shift = |w: i32| match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Center => w / 2,
            HPos::Right => w,
        };
        let left = pos.0 - shift(width(&base)?);
        let mut at = Vec::with_capacity(marks.len());
        for (spacing, end, letter) in marks {
            let centre = left + width(&base[..end])? - width(&letter.to_string())? / 2;
            let w = width(spacing)?;
            at.push((spacing, centre - w / 2 + shift(w)));
        }
        for (spacing, x) in at {
            self.0.draw_text(spacing, style, (x, pos.1))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::split_marks;

    #[test]
    fn a_mark_is_taken_out_and_set_on_its_letter() {
        let (base, marks) = split_marks("γ\u{307} = 10⁻⁴ and γ\u{307}");
        assert_eq!(base, "γ = 10⁻⁴ and γ");
        assert_eq!(marks, vec![("\u{2d9}", "γ".len(), 'γ'), ("\u{2d9}", base.len(), 'γ')]);
        assert_eq!(split_marks("φ_J"), ("φ_J".to_string(), vec![]));
    }
}
