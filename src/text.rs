//! Plain-text layout shared by the reports: aligned tables, and names
//! shortened for display (JSON output keeps them whole).

/// The longest cell a table shows, in characters; longer cells are
/// shortened with `...` in the middle.
pub const MAX_CELL: usize = 80;

/// `text` if it has at most `max` characters, else its start and end around
/// `...`, `max` characters in all.
pub fn shorten(text: &str, max: usize) -> String {
    let n = text.chars().count();
    if n <= max || max < 5 {
        return text.to_string();
    }
    let keep = max - 3;
    let head: String = text.chars().take(keep - keep / 2).collect();
    let tail: String = text.chars().skip(n - keep / 2).collect();
    format!("{head}...{tail}")
}

/// `n` and the noun in the number it needs: `1 tick`, `2 ticks`.
pub fn count(n: u64, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// Rows as left-aligned columns two spaces apart, each line indented by two
/// spaces, trailing blanks trimmed. Cells are shortened to [`MAX_CELL`];
/// padding is written out, never passed to `format!` as a width (a width
/// from user data can exceed what `format!` accepts).
pub fn table(rows: &[Vec<String>]) -> String {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|c| shorten(c, MAX_CELL)).collect())
        .collect();
    let n_cols = cells.iter().map(|r| r.len()).max().unwrap_or(0);
    let widths: Vec<usize> = (0..n_cols)
        .map(|j| {
            cells
                .iter()
                .filter_map(|r| r.get(j))
                .map(|c| c.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for r in &cells {
        let mut line = String::new();
        for (j, c) in r.iter().enumerate() {
            if j > 0 {
                line.push_str("  ");
            }
            line.push_str(c);
            line.extend(std::iter::repeat_n(' ', widths[j] - c.chars().count()));
        }
        out.push_str("  ");
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_count_agrees_with_its_noun() {
        assert_eq!(count(1, "tick", "ticks"), "1 tick");
        assert_eq!(count(0, "tick", "ticks"), "0 ticks");
        assert_eq!(count(2, "behaviour", "behaviours"), "2 behaviours");
    }

    #[test]
    fn columns_align_and_long_cells_are_shortened() {
        let rows = vec![
            vec!["#".to_string(), "name".to_string()],
            vec!["1".to_string(), "a".repeat(70_000)],
        ];
        let t = table(&rows);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "  #  name");
        assert_eq!(lines[1].chars().count(), 2 + 1 + 2 + MAX_CELL);
        assert!(lines[1].contains("..."));
        assert_eq!(shorten("abcdef", 10), "abcdef");
        assert_eq!(shorten("abcdefghijkl", 8), "abc...kl");
    }
}
