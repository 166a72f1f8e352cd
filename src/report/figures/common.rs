//! A legend's shared parts said once: the tags that every entry of a figure carries
//! (`RD`, `N=256`, `γ̇=10^{−4}` ...) move from the entries to the title, so the legend
//! column holds only what tells the entries apart.

use super::Figure;

/// Whether a word of a label names a system: a model or a `name=value`.
fn tag_like(word: &str) -> bool {
    let w = bare(word);
    w == "RD" || w == "CD" || (w.contains('=') && !w.starts_with('=') && !w.ends_with('='))
}

/// A word without the punctuation that joins it to the rest of its label.
fn bare(word: &str) -> &str {
    word.trim_end_matches([':', ','])
}

/// The tags common to every label, in the order of the first.
fn common_tags(labels: &[&str]) -> Vec<String> {
    let Some(first) = labels.first() else { return Vec::new() };
    first
        .split(' ')
        .filter(|w| tag_like(w))
        .map(|w| bare(w).to_string())
        .filter(|t| labels.iter().all(|l| l.split(' ').any(|w| bare(w) == t)))
        .collect()
}

/// `label` without the tags in `common`, keeping the punctuation that joined a removed
/// tag to what follows ("τ, RD N=256" -> "τ"; "RD N=256: β = 2.6" -> "β = 2.6").
fn without(label: &str, common: &[String]) -> String {
    let mut kept: Vec<String> = Vec::new();
    for word in label.split(' ') {
        if common.iter().any(|t| t == bare(word)) {
            let joint = &word[bare(word).len()..];
            if let Some(last) = kept.last_mut()
                && !joint.is_empty()
                && !last.ends_with([':', ','])
            {
                last.push_str(joint);
            }
        } else {
            kept.push(word.to_string());
        }
    }
    let out = kept.join(" ");
    let out = out.trim().trim_end_matches([':', ',']).trim();
    if out.is_empty() { "data".into() } else { out.to_string() }
}

/// The figure with the tags every legend entry shares moved into its title (with two
/// entries or more; one entry says them itself).
pub(super) fn factored(fig: &Figure) -> Figure {
    let labels: Vec<&str> = fig
        .series
        .iter()
        .filter(|s| !s.points.is_empty())
        .map(|s| s.label.as_str())
        .chain(fig.fits.iter().map(|f| f.label.as_str()))
        .collect();
    let common = common_tags(&labels);
    if labels.len() < 2 || common.is_empty() {
        return fig.clone();
    }
    let mut out = fig.clone();
    for s in &mut out.series {
        s.label = without(&s.label, &common);
    }
    for f in &mut out.fits {
        f.label = without(&f.label, &common);
    }
    out.title = format!("{}; {}", fig.title, common.join(" "));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_tags_leave_the_entries_and_the_punctuation_follows() {
        let common = common_tags(&[
            "RD N=256 φ=0.81 γ̇=10^{−4}, seed 0",
            "RD N=256 φ=0.82 γ̇=10^{−4}, seed 0",
            "RD N=256 γ̇=10^{−4}: β = 2.65 ± 0.21",
        ]);
        assert_eq!(common, ["RD", "N=256", "γ̇=10^{−4}"]);
        assert_eq!(without("RD N=256 φ=0.81 γ̇=10^{−4}, seed 0", &common), "φ=0.81, seed 0");
        assert_eq!(
            without("RD N=256 γ̇=10^{−4}: β = 2.65 ± 0.21", &common),
            "β = 2.65 ± 0.21"
        );
        assert_eq!(without("τ, RD N=256 γ̇=10^{−4}", &common), "τ");
        assert_eq!(without("36 η_p, RD N=256 γ̇=10^{−4}", &common), "36 η_p");
        assert_eq!(without("RD N=256 γ̇=10^{−4}", &common), "data");
        // Words that are no tags stay, whatever they share ("β", "=", "±").
        assert_eq!(common_tags(&["a = 1 ± 2", "a = 3 ± 4"]), Vec::<String>::new());
    }
}
