//! Tests of the clearance tables and distances.

use super::*;
use nalgebra::Translation3;

fn scene() -> (Grid, Obstacles) {
    let grid = Grid {
        origin: Vector3::new(-1.0, -1.0, 0.0),
        cell: 0.05,
        dims: [41, 41, 1],
    };
    let at = |x: f64, y: f64, turn: f64| {
        Isometry3::from_parts(
            Translation3::new(x, y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn),
        )
    };
    let obstacles = Obstacles::new(&[
        Obstacle {
            name: "box".into(),
            shape: Shape::Box {
                half: Vector3::new(0.2, 0.05, 0.1),
            },
            pose: at(0.3, 0.2, 0.4),
        },
        Obstacle {
            name: "ball".into(),
            shape: Shape::Sphere { radius: 0.15 },
            pose: at(-0.4, -0.3, 0.0),
        },
        Obstacle {
            name: "post".into(),
            shape: Shape::Cylinder {
                radius: 0.05,
                half_length: 0.3,
            },
            pose: at(-0.5, 0.6, 0.0),
        },
    ]);
    (grid, obstacles)
}

#[test]
fn the_bounded_distance_is_exact_up_to_its_limit() {
    let (grid, obstacles) = scene();
    for i in 0..grid.len() {
        let p = grid.world(grid.point(i));
        let d = obstacles.point_distance(&p);
        for limit in [0.0, 0.05, 0.2, 0.5] {
            let u = obstacles.point_distance_upto(&p, limit);
            if d <= limit {
                assert_eq!(u.to_bits(), d.to_bits(), "at {p:?}, limit {limit}");
            } else {
                assert!(u > limit, "at {p:?}, limit {limit}: {u} (exact {d})");
            }
        }
    }
}

/// The table's verdict at every point and offset, its shortcuts included (both ends far,
/// the midpoint, the point farther than the longest attitude), is the exact capsule
/// query's: clear exactly when the far end is inside the grid and the inflated capsule
/// keeps off every obstacle (but for capsules within rounding of touching, which the
/// table may call blocked). On a planar scene and a spatial one (whose points far from
/// every wall take the whole shell at once), with arms short and long.
#[test]
fn every_verdict_of_the_table_is_the_exact_capsule_query() {
    let (flat, flat_obstacles) = scene();
    let solid = Grid {
        origin: Vector3::new(-0.4, -0.4, -0.3),
        cell: 0.05,
        dims: [17, 17, 13],
    };
    let solid_obstacles = Obstacles::new(&[
        Obstacle {
            name: "slab".into(),
            shape: Shape::Box {
                half: Vector3::new(0.15, 0.05, 0.1),
            },
            pose: Isometry3::from_parts(
                Translation3::new(0.1, 0.05, 0.0),
                UnitQuaternion::from_euler_angles(0.3, 0.2, 0.5),
            ),
        },
        Obstacle {
            name: "ball".into(),
            shape: Shape::Sphere { radius: 0.08 },
            pose: Isometry3::translation(-0.2, 0.2, 0.1),
        },
    ]);
    let cases = [
        (&flat, &flat_obstacles, 0.3, 0.04),
        (&flat, &flat_obstacles, 0.15, 0.1),
        (&flat, &flat_obstacles, 0.5, 0.02),
        (&solid, &solid_obstacles, 0.2, 0.03),
        (&solid, &solid_obstacles, 0.1, 0.06),
    ];
    for (grid, obstacles, length, radius) in cases {
        let shell = Shell::new(length, grid.cell, 0.02, grid.ndim());
        let field = distance_field(grid, obstacles);
        let table = AttitudeTable::build(grid, &shell, radius, obstacles, &field);
        let far = AttitudeTable::field_limit(grid, &shell, radius);
        let (mut far_points, mut near_misses, mut blocked) = (0, 0, 0);
        for (i, &fx) in field.iter().enumerate() {
            let x = grid.point(i);
            far_points += usize::from(fx > far);
            for (k, d) in shell.offsets.iter().enumerate() {
                let y = add(x, *d);
                let want = grid.contains(y)
                    && obstacles
                        .capsule_blocker(&grid.world(x), &grid.world(y), radius)
                        .is_none();
                let got = table.clear(i, k);
                if got != want {
                    // Only a capsule within rounding of the radius may be called blocked
                    // while the exact query (parry's GJK on round shapes) finds it clear.
                    let seg = Capsule::new(
                        Point3::from(grid.world(x)),
                        Point3::from(grid.world(y)),
                        0.0,
                    );
                    let gap = (0..obstacles.names.len())
                        .map(|j| obstacles.segment_distance(&seg, j))
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        !got && gap <= radius + 1e-6,
                        "point {x:?}, offset {d:?}, length {length}, radius {radius}: table {got}, exact gap {gap}"
                    );
                }
                blocked += usize::from(grid.contains(y) && !want);
                // Blocked from a point farther than half the longest attitude (plus the
                // radius) from every obstacle: what a far test any shorter would miss.
                near_misses += usize::from(!want && grid.contains(y) && fx > far / 2.0);
            }
        }
        assert!(
            far_points > 0 && blocked > 0 && near_misses > 0,
            "{length} {radius}: {far_points} far points, {blocked} blocked, {near_misses} blocked from beyond half the far distance"
        );
    }
}

#[test]
fn a_table_built_at_some_points_agrees_with_the_full_table_there_and_reads_only_there() {
    let (grid, obstacles) = scene();
    let shell = Shell::new(0.3, grid.cell, 0.02, 2);
    let radius = 0.04;
    let full = AttitudeTable::build(
        &grid,
        &shell,
        radius,
        &obstacles,
        &distance_field(&grid, &obstacles),
    );
    // A disc of 8 cells around (0.2, 0.0), next to the box.
    let at: Vec<bool> = (0..grid.len())
        .map(|i| {
            let p = grid.point(i);
            (p[0] - 24).pow(2) + (p[1] - 20).pow(2) <= 64
        })
        .collect();
    let field = LazyField::new(
        &grid,
        &obstacles,
        AttitudeTable::field_limit(&grid, &shell, radius),
    );
    let part = AttitudeTable::build_at(&grid, &shell, radius, &obstacles, &field, &at);
    assert_eq!(part.points(), at.iter().filter(|&&a| a).count());
    assert!(field.computed() < grid.len());
    assert!(part.exact_queries < full.exact_queries);
    for (i, &here) in at.iter().enumerate() {
        assert_eq!(part.evaluated(i), here);
        if here {
            for k in 0..shell.len() {
                assert_eq!(part.clear(i, k), full.clear(i, k), "point {i}, offset {k}");
            }
        }
    }
    let missed = at.iter().position(|&a| !a).expect("a point left out");
    let read = std::panic::catch_unwind(|| part.clear(missed, 0));
    assert!(read.is_err(), "a read where the table was not built panics");
}

/// The grid point [`Midpoints`] names for an attitude lies between its ends, and its distance
/// field less the gap never exceeds the distance of the attitude's midpoint (what lets the
/// table skip the midpoint's query). The gap is needed: somewhere the field there is more
/// than the midpoint's distance.
#[test]
fn the_midpoint_bound_never_exceeds_the_midpoint_distance() {
    let (flat, obstacles) = scene();
    let solid = Grid {
        origin: Vector3::new(-1.0, -1.0, -0.3),
        cell: 0.05,
        dims: [41, 41, 13],
    };
    let mut over = 0;
    for (grid, length) in [(&flat, 0.3), (&flat, 0.15), (&solid, 0.2)] {
        let shell = Shell::new(length, grid.cell, 0.02, grid.ndim());
        let mids = Midpoints::new(grid, &shell);
        let field = distance_field(grid, &obstacles);
        for i in (0..grid.len()).step_by(7) {
            let x = grid.point(i);
            for (k, d) in shell.offsets.iter().enumerate() {
                let y = add(x, *d);
                if !grid.contains(y) {
                    continue;
                }
                let g = grid.point(mids.at(i, k));
                assert!(
                    (0..3).all(|a| x[a].min(y[a]) <= g[a] && g[a] <= x[a].max(y[a])),
                    "{x:?} + {d:?}: {g:?} between the ends"
                );
                let m = (grid.world(x) + grid.world(y)) / 2.0;
                let exact = obstacles.point_distance(&m);
                let near = field[mids.at(i, k)];
                assert!(
                    near - mids.gap[k] <= exact,
                    "{x:?} + {d:?}: bound {} over the midpoint's {exact}",
                    near - mids.gap[k]
                );
                over += usize::from(near > exact + 1e-9);
            }
        }
    }
    assert!(over > 0, "the field at the grid point alone is no bound");
}
