//! The least-ratio walk along a path: the certificate of the generated
//! problems (`crate::generate`) and the planner's last warm start when the
//! continuation sample by sample dead-ends.
//!
//! At each point along the path the previous point's pose projected onto
//! the point ([`nearest_pose`]) or, where that does not hold, the
//! per-sample least-ratio search ([`least_ratio_pose`]) from the previous
//! pose, then with seeded starts besides, finds a pose with the static tip
//! on the point, inside every joint limit and the clearance, every holding
//! ratio within `limits.force_margin`, and within [`WALK_STEP`] of the
//! previous pose. Each point takes a pose within the walk's aim (the
//! planner's: the load limit `limits.force_margin - planner.load_headroom`,
//! which leaves the time law its dynamic share) where one of the three
//! finds one, one within the margin only where none does. Where that walk dead-ends it backs up: forwards from
//! other first poses on distinct branches of the redundancy (seeded starts
//! each polished by the least-ratio search alone), then backwards from as
//! many poses at the last point.

use super::{LeastPose, PlannerSettings, least_ratio_pose, nearest_pose};
use crate::model::Model;

/// rad, largest joint change between consecutive poses of a walk.
pub const WALK_STEP: f64 = 0.35;

/// Where a walk stopped.
#[derive(Debug, Clone)]
pub struct Dead {
    /// The point and what stopped the walk there.
    pub why: String,
    /// Set when the per-sample search finds no pose within the margin at
    /// the point (a refusal's certificate): "91.2 % of cylinder 2".
    pub unholdable: Option<String>,
}

/// Whether the joints `o_2 .. o_n` of `l` keep the clearance (the static
/// tip, the last of `l.points`, is on the path's point and not held to it).
fn clear(set: &PlannerSettings, l: &LeastPose) -> bool {
    let joints = &l.points[..l.points.len().saturating_sub(1)];
    joints
        .iter()
        .all(|q| q[1] >= set.ground_y + set.clearance - 1e-6)
}

/// Whether `l` is inside every joint limit and the clearance.
fn inside(set: &PlannerSettings, l: &LeastPose) -> bool {
    l.alpha
        .iter()
        .zip(&set.joint_limits)
        .all(|(a, lim)| *a >= lim[0] - 1e-9 && *a <= lim[1] + 1e-9)
        && clear(set, l)
}

/// Largest joint change (rad) between the poses `a` and `b`.
pub fn step(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Walk the points `pts` from the pose `first` at `pts[0]` (module doc),
/// aiming at holding ratios within `aim` (at most `limits.force_margin`).
pub fn walk(
    model: &Model,
    set: &PlannerSettings,
    pts: &[[f64; 2]],
    first: Option<LeastPose>,
    aim: f64,
) -> Result<Vec<Vec<f64>>, Dead> {
    let aim = aim.min(set.force_margin);
    let dead = |why: String| Dead {
        why,
        unholdable: None,
    };
    let mut poses: Vec<Vec<f64>> = Vec::with_capacity(pts.len());
    let mut first = first;
    for (k, &p) in pts.iter().enumerate() {
        let pose = match poses.last() {
            None => first.take(),
            Some(prev) => {
                // The previous pose projected onto the point (the planner's
                // own continuation step) first, then the least-ratio search
                // from it, then with seeded starts besides.
                let fits =
                    |l: &LeastPose, lim: f64| l.ratio <= lim && step(prev, &l.alpha) <= WALK_STEP;
                let nearest = nearest_pose(model, set, p, prev);
                if let Some(l) = nearest.as_ref().filter(|l| fits(l, aim)) {
                    Some(l.clone())
                } else {
                    let near = least_ratio_pose(model, set, p, std::slice::from_ref(prev), 0, 0);
                    if let Some(l) = near.as_ref().filter(|l| fits(l, aim)) {
                        Some(l.clone())
                    } else {
                        let wide = least_ratio_pose(
                            model,
                            set,
                            p,
                            std::slice::from_ref(prev),
                            12,
                            k as u64,
                        );
                        let cands = [&wide, &nearest, &near];
                        [aim, set.force_margin]
                            .iter()
                            .find_map(|&lim| {
                                cands
                                    .iter()
                                    .find_map(|c| c.as_ref().filter(|l| fits(l, lim)))
                            })
                            .cloned()
                            .or(wide)
                    }
                }
            }
        };
        let Some(l) = pose else {
            return Err(dead(format!("point {k}: no pose reaches it")));
        };
        if l.ratio > set.force_margin {
            return Err(Dead {
                why: format!("point {k}: least ratio {:.3} above the margin", l.ratio),
                unholdable: Some(format!(
                    "{:.1} % of cylinder {}",
                    100.0 * l.ratio,
                    l.joint.map_or(0, |j| j + 1)
                )),
            });
        }
        if !inside(set, &l) {
            return Err(dead(format!("point {k}: pose outside the limits")));
        }
        if let Some(prev) = poses.last()
            && step(prev, &l.alpha) > WALK_STEP
        {
            return Err(dead(format!(
                "point {k}: the pose jumps {:.3} rad",
                step(prev, &l.alpha)
            )));
        }
        poses.push(l.alpha);
    }
    Ok(poses)
}

/// Poses on `p` within the margin on distinct branches: each start of
/// `starts` (rad) polished by the least-ratio search from it alone (so each
/// stays on its own branch), those within `limits.force_margin` kept unless
/// within 0.05 rad of one kept before.
pub fn branch_poses(
    model: &Model,
    set: &PlannerSettings,
    p: [f64; 2],
    starts: Vec<Vec<f64>>,
) -> Vec<LeastPose> {
    let mut out: Vec<LeastPose> = Vec::new();
    for a in starts {
        if let Some(l) = least_ratio_pose(model, set, p, &[a], 0, 0)
            && l.ratio <= set.force_margin
            && out.iter().all(|o| step(&o.alpha, &l.alpha) > 0.05)
        {
            out.push(l);
        }
    }
    out
}

/// [`walk`] from `first` aiming at `aim`; where it dead-ends and `stop` does not accept the
/// dead end as final, again forwards from the [`branch_poses`] of
/// `starts(0)` at the first point, then backwards from those of `starts(1)`
/// at the last point (the walk is symmetric in the direction of travel).
/// The first walk's dead end when none gets through.
pub fn walk_backed_up(
    model: &Model,
    set: &PlannerSettings,
    pts: &[[f64; 2]],
    first: Option<LeastPose>,
    starts: impl Fn(u64) -> Vec<Vec<f64>>,
    stop: impl Fn(&Dead) -> bool,
    aim: f64,
) -> Result<Vec<Vec<f64>>, Dead> {
    let dead = match walk(model, set, pts, first, aim) {
        Ok(poses) => return Ok(poses),
        Err(d) => d,
    };
    if stop(&dead) || pts.is_empty() {
        return Err(dead);
    }
    let last = pts.len() - 1;
    let mut rev = pts.to_vec();
    rev.reverse();
    for (from_end, p) in [(false, pts[0]), (true, pts[last])] {
        for start in branch_poses(model, set, p, starts(from_end as u64)) {
            let route = if from_end { &rev[..] } else { pts };
            if let Ok(mut poses) = walk(model, set, route, Some(start), aim) {
                if from_end {
                    poses.reverse();
                }
                return Ok(poses);
            }
        }
    }
    Err(dead)
}

/// Poses kept per point by [`walk_branches`].
pub const BRANCHES: usize = 6;

/// The walk over several branches at once, for where [`walk_backed_up`]
/// dead-ends: at every point up to [`BRANCHES`] poses are kept, each within
/// the margin, inside the limits and within [`WALK_STEP`] of a pose kept at
/// the previous point (its parent). A point's candidates are, from every
/// pose kept before, its projection ([`nearest_pose`]) and the least-ratio
/// search from it, and the [`branch_poses`] of `starts(k)` joined to the
/// nearest pose kept before when within the step; those within `aim` come
/// first, then by ratio, each at least 0.05 rad from one taken. The first
/// point's poses are `firsts` and the branch poses of `starts(0)`. So a
/// walk that the greedy one misses because its first choice drifts to the
/// edge of the holding poses and closes (a branch that ends) is found when
/// another kept branch goes on. The sequence back from any pose at the
/// last point; the point where every branch ended otherwise, with the
/// least ratio of the poses found there (the search's certificate).
/// Work: at most `2 BRANCHES + starts(k).len()` searches per point.
pub fn walk_branches(
    model: &Model,
    set: &PlannerSettings,
    pts: &[[f64; 2]],
    firsts: Vec<LeastPose>,
    starts: impl Fn(usize) -> Vec<Vec<f64>>,
    aim: f64,
) -> Result<Vec<Vec<f64>>, Dead> {
    let aim = aim.min(set.force_margin);
    // (pose, parent index at the previous point)
    let mut levels: Vec<Vec<(LeastPose, usize)>> = Vec::with_capacity(pts.len());
    let keep = |cands: Vec<(LeastPose, usize)>| -> Vec<(LeastPose, usize)> {
        let mut c: Vec<(LeastPose, usize)> = cands
            .into_iter()
            .filter(|(l, _)| l.ratio <= set.force_margin && inside(set, l))
            .collect();
        c.sort_by(|a, b| {
            (a.0.ratio > aim)
                .cmp(&(b.0.ratio > aim))
                .then(a.0.ratio.total_cmp(&b.0.ratio))
        });
        let mut out: Vec<(LeastPose, usize)> = Vec::new();
        for x in c {
            if out.len() >= BRANCHES {
                break;
            }
            if out.iter().all(|o| step(&o.0.alpha, &x.0.alpha) > 0.05) {
                out.push(x);
            }
        }
        out
    };
    for (k, &p) in pts.iter().enumerate() {
        let mut cands: Vec<(LeastPose, usize)> = Vec::new();
        if k == 0 {
            cands.extend(firsts.iter().cloned().map(|l| (l, 0)));
            cands.extend(
                branch_poses(model, set, p, starts(0))
                    .into_iter()
                    .map(|l| (l, 0)),
            );
        } else {
            let prev = &levels[k - 1];
            for (j, (q, _)) in prev.iter().enumerate() {
                let near = |l: &LeastPose| step(&q.alpha, &l.alpha) <= WALK_STEP;
                if let Some(l) = nearest_pose(model, set, p, &q.alpha).filter(near) {
                    cands.push((l, j));
                }
                if let Some(l) =
                    least_ratio_pose(model, set, p, std::slice::from_ref(&q.alpha), 0, 0)
                        .filter(near)
                {
                    cands.push((l, j));
                }
            }
            for l in branch_poses(model, set, p, starts(k)) {
                let parent = prev
                    .iter()
                    .enumerate()
                    .map(|(j, (q, _))| (j, step(&q.alpha, &l.alpha)))
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((j, d)) = parent
                    && d <= WALK_STEP
                {
                    cands.push((l, j));
                }
            }
        }
        let least = cands
            .iter()
            .map(|c| c.0.ratio)
            .fold(f64::INFINITY, f64::min);
        let kept = keep(cands);
        if kept.is_empty() {
            let why = if least.is_finite() {
                format!(
                    "point {k}: none of {BRANCHES} branches goes on within the margin and {WALK_STEP} rad (least ratio found there {least:.3})"
                )
            } else {
                format!("point {k}: no pose reaches it from the branches kept")
            };
            return Err(Dead {
                why,
                unholdable: None,
            });
        }
        levels.push(kept);
    }
    let mut poses = Vec::with_capacity(pts.len());
    let mut j = 0;
    for lv in levels.iter().rev() {
        poses.push(lv[j].0.alpha.clone());
        j = lv[j].1;
    }
    poses.reverse();
    Ok(poses)
}
