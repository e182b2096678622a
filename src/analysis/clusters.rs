//! Clusters: connected components of bodies joined by particle-particle contacts.
//!
//! Two included bodies are in the same cluster when a chain of contacts between included
//! bodies joins them (a contact to an excluded body does not join anything). `include` limits
//! the graph to a subset (e.g. the bodies above a height); every included body is in exactly
//! one cluster, an isolated one in a cluster of its own. Used for the pull test: the cluster
//! containing the hook body is what the hook lifts. Output order is deterministic: each
//! cluster's bodies ascending, clusters by size descending then by smallest body.

use super::contact::ContactRecord;
use super::error::AnalysisError;

/// The clusters of the included bodies (`include = None`: all `n_bodies`).
pub fn clusters(
    contacts: &[ContactRecord],
    n_bodies: usize,
    include: Option<&[bool]>,
) -> Result<Vec<Vec<u32>>, AnalysisError> {
    if let Some(mask) = include {
        if mask.len() != n_bodies {
            return Err(AnalysisError::LengthMismatch {
                what: "bodies and include mask",
                left: n_bodies,
                right: mask.len(),
            });
        }
    }
    let included = |b: usize| include.is_none_or(|m| m[b]);
    let mut parent: Vec<usize> = (0..n_bodies).collect();
    for c in contacts {
        let a = c.body_a as usize;
        let Some((b, _)) = c.other_body() else {
            continue;
        };
        let b = b as usize;
        for x in [a, b] {
            if x >= n_bodies {
                return Err(AnalysisError::IndexOutOfRange {
                    what: "body",
                    index: x,
                    len: n_bodies,
                });
            }
        }
        if included(a) && included(b) {
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            // The smaller index becomes the root: deterministic whatever the contact order.
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut by_root: Vec<Vec<u32>> = vec![Vec::new(); n_bodies];
    for b in (0..n_bodies).filter(|&b| included(b)) {
        let r = find(&mut parent, b);
        by_root[r].push(b as u32);
    }
    let mut out: Vec<Vec<u32>> = by_root.into_iter().filter(|c| !c.is_empty()).collect();
    out.sort_by(|x, y| y.len().cmp(&x.len()).then(x[0].cmp(&y[0])));
    Ok(out)
}

/// The cluster containing `body`, or `None` when `body` is not included.
pub fn cluster_containing(
    contacts: &[ContactRecord],
    n_bodies: usize,
    include: Option<&[bool]>,
    body: u32,
) -> Result<Option<Vec<u32>>, AnalysisError> {
    if body as usize >= n_bodies {
        return Err(AnalysisError::IndexOutOfRange {
            what: "body",
            index: body as usize,
            len: n_bodies,
        });
    }
    Ok(clusters(contacts, n_bodies, include)?
        .into_iter()
        .find(|c| c.binary_search(&body).is_ok()))
}

/// Root of `x`, halving the path on the way.
fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::super::contact::tests::pair;
    use super::super::contact::ContactOther;
    use super::*;

    fn graph() -> Vec<ContactRecord> {
        // 0-1-2 chain, 3-4 pair, 5 alone, 6-7 joined only through 8.
        let e = [(0, 1), (2, 1), (3, 4), (6, 8), (8, 7)];
        let mut c: Vec<ContactRecord> = e
            .iter()
            .map(|&(a, b)| pair(a, b, [0.0, 0.0, 1.0], 1.0))
            .collect();
        c.push(ContactRecord {
            other: ContactOther::Wall { wall: 0 },
            ..pair(5, 0, [0.0, 0.0, 1.0], 1.0)
        });
        c
    }

    #[test]
    fn components_of_a_hand_made_graph() {
        let all = clusters(&graph(), 9, None).unwrap();
        assert_eq!(all, vec![vec![0, 1, 2], vec![6, 7, 8], vec![3, 4], vec![5]]);
    }

    #[test]
    fn a_subset_cuts_links_and_the_hook_cluster_is_found() {
        let mut mask = vec![true; 9];
        mask[8] = false;
        mask[1] = false;
        let sub = clusters(&graph(), 9, Some(&mask)).unwrap();
        assert_eq!(
            sub,
            vec![vec![3, 4], vec![0], vec![2], vec![5], vec![6], vec![7]]
        );
        assert_eq!(
            cluster_containing(&graph(), 9, None, 7).unwrap(),
            Some(vec![6, 7, 8])
        );
        assert_eq!(
            cluster_containing(&graph(), 9, Some(&mask), 8).unwrap(),
            None
        );
        assert!(cluster_containing(&graph(), 9, None, 9).is_err());
        assert!(clusters(&graph(), 8, None).is_err());
        assert!(clusters(&graph(), 9, Some(&mask[..3])).is_err());
    }
}
