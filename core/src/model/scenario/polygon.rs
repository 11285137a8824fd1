//! What makes an object's polygon usable: simple, counter-clockwise, within
//! the limits; and the cone its contact vertex spans.
use super::{invalid, limits, ObjectSpec, ScenarioError};

/// Checks an object on its own (before its frame is derived from it): a
/// simple counter-clockwise polygon (no repeated vertex, no edges crossing)
/// within [`limits::LENGTH`], its indices, centre of mass and mass.
pub fn validate_object(o: &ObjectSpec) -> Result<(), ScenarioError> {
    let n = o.polygon.len();
    if n < 3 {
        return Err(invalid(
            "object.polygon",
            format!("{n} vertices"),
            "needs at least 3 vertices",
        ));
    }
    for (i, v) in o.polygon.iter().enumerate() {
        limits::LENGTH.check_all(&format!("object.polygon[{i}]"), v)?;
    }
    simple_polygon(&o.polygon)?;
    let area2: f64 = (0..n)
        .map(|i| {
            let (a, b) = (o.polygon[i], o.polygon[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum();
    if area2 <= 0.0 {
        return Err(invalid(
            "object.polygon",
            format!("signed area {}", limits::show(area2 / 2.0)),
            "vertices must be counter-clockwise with non-zero area",
        ));
    }
    if o.pivot >= n {
        return Err(invalid(
            "object.pivot",
            o.pivot,
            &format!("must index the polygon (0..{n})"),
        ));
    }
    if o.contact >= n || o.contact == o.pivot {
        return Err(invalid(
            "object.contact",
            o.contact,
            "must index the polygon and differ from the pivot",
        ));
    }
    // The tool pushes B: a reflex vertex has no cone of directions to push.
    let (p, b, q) = (
        o.polygon[(o.contact + n - 1) % n],
        o.polygon[o.contact],
        o.polygon[(o.contact + 1) % n],
    );
    if (b[0] - p[0]) * (q[1] - b[1]) - (b[1] - p[1]) * (q[0] - b[0]) <= 0.0 {
        return Err(invalid(
            "object.contact",
            o.contact,
            "must be a convex vertex (interior angle below 180°)",
        ));
    }
    limits::LENGTH.check_all("object.com", &o.com)?;
    limits::LENGTH.check_all("object.p_a", &o.p_a)?;
    limits::OBJECT_MASS.check("object.mass", o.mass)?;
    if let Some(r) = o.rho {
        limits::RHO.check("object.rho", r)?;
    }
    if let Some(p) = o.phi_v_deg {
        limits::ANGLE.check("object.phi_v", p.to_radians())?;
    }
    Ok(())
}

/// No two vertices closer than [`limits::MIN_VERTEX_GAP`], no two edges
/// that do not share a vertex touching.
fn simple_polygon(p: &[[f64; 2]]) -> Result<(), ScenarioError> {
    let n = p.len();
    for i in 0..n {
        for j in i + 1..n {
            let d = (p[i][0] - p[j][0]).hypot(p[i][1] - p[j][1]);
            if d < limits::MIN_VERTEX_GAP {
                return Err(invalid(
                    &format!("object.polygon[{j}]"),
                    format!("{:?}", p[j]),
                    &format!(
                        "repeats vertex {i} (vertices must be at least {} mm apart)",
                        limits::MIN_VERTEX_GAP * 1e3
                    ),
                ));
            }
        }
    }
    let edge = |i: usize| (p[i], p[(i + 1) % n]);
    for i in 0..n {
        for j in i + 1..n {
            // Adjacent edges share a vertex (edge n-1 and edge 0 too).
            if j == i + 1 || (i == 0 && j == n - 1) {
                continue;
            }
            let ((a, b), (c, d)) = (edge(i), edge(j));
            if segments_touch(a, b, c, d) {
                return Err(invalid(
                    "object.polygon",
                    format!("edges {i}–{} and {j}–{}", (i + 1) % n, (j + 1) % n),
                    "cross: the polygon must be simple (not self-intersecting)",
                ));
            }
        }
    }
    Ok(())
}

/// Whether segments ab and cd have a point in common.
fn segments_touch(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let cross = |o: [f64; 2], p: [f64; 2], q: [f64; 2]| {
        (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    };
    let on = |o: [f64; 2], p: [f64; 2], q: [f64; 2]| {
        q[0] >= o[0].min(p[0])
            && q[0] <= o[0].max(p[0])
            && q[1] >= o[1].min(p[1])
            && q[1] <= o[1].max(p[1])
    };
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

/// The vertex cone at polygon vertex `i` (counter-clockwise polygon): the
/// frame angle φ_V whose y-axis bisects the inward directions at the vertex,
/// and ρ = tan of the half-angle, (π - interior angle)/2.
pub fn vertex_cone(poly: &[[f64; 2]], i: usize) -> (f64, f64) {
    let n = poly.len();
    let (p, v, q) = (poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n]);
    // Outward normals of the two edges meeting at v (CCW: normal = (dy, -dx)).
    let unit = |a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        [dy / l, -dx / l]
    };
    let (n1, n2) = (unit(p, v), unit(v, q));
    let bis = [-(n1[0] + n2[0]), -(n1[1] + n2[1])];
    let half = 0.5 * (n1[0] * n2[0] + n1[1] * n2[1]).clamp(-1.0, 1.0).acos();
    // Frame angle a has y-axis (-sin a, cos a) = bis / |bis|.
    let phi = (-bis[0]).atan2(bis[1]);
    (phi.rem_euclid(std::f64::consts::TAU), half.tan())
}
