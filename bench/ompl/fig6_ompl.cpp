// fig6_ompl: plan a planar serial chain of hinges (about z) through axis-aligned boxes with
// OMPL 1.5, using the same capsule test as bfa: every arm is a segment whose capsule, inflated
// by the safety margin (radius + margin), keeps a positive distance from every box; non-adjacent
// arms keep their capsules at least arm_margin apart; every capsule end stays inside the
// workspace bounds (bfa's grid). Written for bench/ompl-compare.py, which writes the scene file.
//
//   fig6_ompl plan  SCENE --planner NAME --seed N --time SECONDS [--metric reach|uniform]
//                         [--projection tip|random] [--resolution METRES]
//   fig6_ompl check SCENE STATES [--motion] [--resolution METRES]
//   fig6_ompl planners
//
// `plan` prints one JSON line: status, first-solution time, path length and the clearance
// the raw (unsimplified) first solution keeps, re-checked densely. `check` prints one JSON line
// per state of STATES (one line of joint angles each; '#' starts a comment) and, with
// --motion, one summary line for the motion through them (linear in the raw angles, as bfa's
// plans are replayed), sampled so that no arm point moves more than --resolution between samples.
//
// Scene file (plain text, one record per line, '#' comments):
//   links N
//   link OX OY AX AY BX BY R   (N lines: body offset in the parent body's frame, the first from
//                               the world; the hinge sits at the body origin; capsule segment
//                               A-B in the body frame; radius R)
//   boxes M
//   box CX CY HX HY NAME       (M lines: centre and half extents in the plane)
//   bounds XMIN YMIN XMAX YMAX (or: bounds none)
//   margin M                   (added to every arm radius for the box test)
//   arm_margin M               (gap kept between the capsules of non-adjacent arms)
//   self_collision 0|1
//   start Q1 .. QN
//   goal Q1 .. QN

#include <ompl/base/DiscreteMotionValidator.h>
#include <ompl/base/ProjectionEvaluator.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/SO2StateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/est/BiEST.h>
#include <ompl/geometric/planners/est/EST.h>
#include <ompl/geometric/planners/est/ProjEST.h>
#include <ompl/geometric/planners/kpiece/BKPIECE1.h>
#include <ompl/geometric/planners/kpiece/KPIECE1.h>
#include <ompl/geometric/planners/kpiece/LBKPIECE1.h>
#include <ompl/geometric/planners/pdst/PDST.h>
#include <ompl/geometric/planners/prm/LazyPRM.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/geometric/planners/rrt/BiTRRT.h>
#include <ompl/geometric/planners/rrt/LazyRRT.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/TRRT.h>
#include <ompl/geometric/planners/sbl/SBL.h>
#include <ompl/geometric/planners/stride/STRIDE.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace ob = ompl::base;
namespace og = ompl::geometric;

// ---------------------------------------------------------------- geometry (2D)

struct V2
{
    double x, y;
};
static V2 operator+(V2 a, V2 b) { return {a.x + b.x, a.y + b.y}; }
static V2 operator-(V2 a, V2 b) { return {a.x - b.x, a.y - b.y}; }
static V2 operator*(double s, V2 a) { return {s * a.x, s * a.y}; }
static double dot(V2 a, V2 b) { return a.x * b.x + a.y * b.y; }
static double cross(V2 a, V2 b) { return a.x * b.y - a.y * b.x; }
static double norm(V2 a) { return std::sqrt(dot(a, a)); }

struct Box
{
    V2 c, h;  // centre, half extents (axis-aligned)
    std::string name;
};

// Distance from point p to segment a-b.
static double pointSegment(V2 p, V2 a, V2 b)
{
    V2 d = b - a;
    double l2 = dot(d, d);
    double t = l2 > 0 ? std::clamp(dot(p - a, d) / l2, 0.0, 1.0) : 0.0;
    return norm(p - (a + t * d));
}

// Distance from point p to the (solid) box: 0 inside.
static double pointBox(V2 p, const Box &b)
{
    double dx = std::max(std::fabs(p.x - b.c.x) - b.h.x, 0.0);
    double dy = std::max(std::fabs(p.y - b.c.y) - b.h.y, 0.0);
    return std::sqrt(dx * dx + dy * dy);
}

// Does segment a-b meet the (solid) box? Liang-Barsky clipping.
static bool segmentHitsBox(V2 a, V2 b, const Box &bx)
{
    double t0 = 0.0, t1 = 1.0;
    V2 d = b - a;
    const double p[4] = {-d.x, d.x, -d.y, d.y};
    const double q[4] = {a.x - (bx.c.x - bx.h.x), (bx.c.x + bx.h.x) - a.x, a.y - (bx.c.y - bx.h.y),
                         (bx.c.y + bx.h.y) - a.y};
    for (int i = 0; i < 4; ++i)
    {
        if (p[i] == 0.0)
        {
            if (q[i] < 0.0)
                return false;
        }
        else
        {
            double r = q[i] / p[i];
            if (p[i] < 0.0)
                t0 = std::max(t0, r);
            else
                t1 = std::min(t1, r);
            if (t0 > t1)
                return false;
        }
    }
    return true;
}

// Exact distance between segment a-b and the solid box: 0 if they meet; else, both being convex
// and disjoint in the plane, the closest pair has a vertex of one of them: the smaller of the
// segment ends' distances to the box and the box corners' distances to the segment.
static double segmentBox(V2 a, V2 b, const Box &bx)
{
    if (segmentHitsBox(a, b, bx))
        return 0.0;
    double d = std::min(pointBox(a, bx), pointBox(b, bx));
    for (int sx = -1; sx <= 1; sx += 2)
        for (int sy = -1; sy <= 1; sy += 2)
            d = std::min(d, pointSegment({bx.c.x + sx * bx.h.x, bx.c.y + sy * bx.h.y}, a, b));
    return d;
}

// Exact distance between segments a-b and c-d in the plane.
static double segmentSegment(V2 a, V2 b, V2 c, V2 d)
{
    V2 r = b - a, s = d - c;
    double den = cross(r, s);
    if (den != 0.0)
    {
        double t = cross(c - a, s) / den, u = cross(c - a, r) / den;
        if (t >= 0.0 && t <= 1.0 && u >= 0.0 && u <= 1.0)
            return 0.0;
    }
    return std::min(std::min(pointSegment(a, c, d), pointSegment(b, c, d)),
                    std::min(pointSegment(c, a, b), pointSegment(d, a, b)));
}

// Squared distance between segments p1-q1 and p2-q2 from their closest points (Ericson,
// Real-Time Collision Detection, 5.1.9); crossing segments in the plane give 0. The validity
// test uses it; measure() uses segmentSegment (the two agree, see the README).
static double segmentSegment2(V2 p1, V2 q1, V2 p2, V2 q2)
{
    const double eps = 1e-18;
    V2 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
    double a = dot(d1, d1), e = dot(d2, d2), f = dot(d2, r);
    double s = 0.0, t = 0.0;
    if (a <= eps && e <= eps)
        return dot(r, r);
    if (a <= eps)
        t = std::clamp(f / e, 0.0, 1.0);
    else
    {
        double c = dot(d1, r);
        if (e <= eps)
            s = std::clamp(-c / a, 0.0, 1.0);
        else
        {
            double b = dot(d1, d2), denom = a * e - b * b;
            s = denom > 0.0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
            t = (b * s + f) / e;
            if (t < 0.0)
            {
                t = 0.0;
                s = std::clamp(-c / a, 0.0, 1.0);
            }
            else if (t > 1.0)
            {
                t = 1.0;
                s = std::clamp((b - c) / a, 0.0, 1.0);
            }
        }
    }
    V2 w = (p1 + s * d1) - (p2 + t * d2);
    return dot(w, w);
}

// ---------------------------------------------------------------- scene

struct Link
{
    V2 offset;  // body origin in the parent body's frame (the first: in the world)
    V2 a, b;    // capsule segment in the body frame
    double r;   // capsule radius
};

struct Scene
{
    std::vector<Link> links;
    std::vector<Box> boxes;
    bool hasBounds = false;
    double bmin[2] = {0, 0}, bmax[2] = {0, 0};
    double margin = 0.0, armMargin = 0.0;
    bool selfCollision = true;
    std::vector<double> start, goal;
    std::vector<double> reach;  // per joint: largest distance from the joint to any capsule end beyond it
};

static Scene readScene(const std::string &path)
{
    std::ifstream in(path);
    if (!in)
        throw std::runtime_error("cannot read scene file " + path);
    Scene sc;
    std::string line;
    auto readVec = [](std::istringstream &ss) {
        std::vector<double> v;
        double x;
        while (ss >> x)
            v.push_back(x);
        return v;
    };
    while (std::getline(in, line))
    {
        auto hash = line.find('#');
        if (hash != std::string::npos)
            line.erase(hash);
        std::istringstream ss(line);
        std::string key;
        if (!(ss >> key))
            continue;
        if (key == "links" || key == "boxes")
            continue;  // counts are informative; the records follow
        if (key == "link")
        {
            Link l;
            if (!(ss >> l.offset.x >> l.offset.y >> l.a.x >> l.a.y >> l.b.x >> l.b.y >> l.r))
                throw std::runtime_error("bad link line: " + line);
            sc.links.push_back(l);
        }
        else if (key == "box")
        {
            Box b;
            if (!(ss >> b.c.x >> b.c.y >> b.h.x >> b.h.y))
                throw std::runtime_error("bad box line: " + line);
            ss >> b.name;
            sc.boxes.push_back(b);
        }
        else if (key == "bounds")
        {
            std::string t[4];
            ss >> t[0] >> t[1] >> t[2] >> t[3];
            if (t[0] != "none")
            {
                try
                {
                    sc.bmin[0] = std::stod(t[0]);
                    sc.bmin[1] = std::stod(t[1]);
                    sc.bmax[0] = std::stod(t[2]);
                    sc.bmax[1] = std::stod(t[3]);
                }
                catch (const std::exception &)
                {
                    throw std::runtime_error("bad bounds line: " + line);
                }
                sc.hasBounds = true;
            }
        }
        else if (key == "margin")
            ss >> sc.margin;
        else if (key == "arm_margin")
            ss >> sc.armMargin;
        else if (key == "self_collision")
        {
            int v = 1;
            ss >> v;
            sc.selfCollision = v != 0;
        }
        else if (key == "start")
            sc.start = readVec(ss);
        else if (key == "goal")
            sc.goal = readVec(ss);
        else
            throw std::runtime_error("unknown scene record '" + key + "'");
    }
    const size_t n = sc.links.size();
    if (n == 0)
        throw std::runtime_error("scene has no links");
    if (sc.start.size() != n || sc.goal.size() != n)
        throw std::runtime_error("start/goal need one angle per link");
    // reach[j]: a bound on |p - joint_j| for every capsule point p of links j..n-1, whatever the
    // configuration: the offsets' lengths along the chain plus the farther capsule end.
    sc.reach.assign(n, 0.0);
    for (size_t j = 0; j < n; ++j)
    {
        double along = 0.0, best = 0.0;
        for (size_t k = j; k < n; ++k)
        {
            if (k > j)
                along += norm(sc.links[k].offset);
            best = std::max(best, along + std::max(norm(sc.links[k].a), norm(sc.links[k].b)));
        }
        sc.reach[j] = best;
    }
    return sc;
}

// World segments of all capsules at joint angles q.
static void forward(const Scene &sc, const double *q, std::vector<V2> &A, std::vector<V2> &B)
{
    const size_t n = sc.links.size();
    A.resize(n);
    B.resize(n);
    V2 p{0, 0};
    double phi = 0.0;
    for (size_t i = 0; i < n; ++i)
    {
        const Link &l = sc.links[i];
        double c = std::cos(phi), s = std::sin(phi);
        p = p + V2{c * l.offset.x - s * l.offset.y, s * l.offset.x + c * l.offset.y};
        phi += q[i];
        c = std::cos(phi);
        s = std::sin(phi);
        A[i] = p + V2{c * l.a.x - s * l.a.y, s * l.a.x + c * l.a.y};
        B[i] = p + V2{c * l.b.x - s * l.b.y, s * l.b.x + c * l.b.y};
    }
}

struct Clearance
{
    double obstacle = std::numeric_limits<double>::infinity();  // min capsule surface to box
    double arm = std::numeric_limits<double>::infinity();       // min surface gap, non-adjacent arms
    bool inBounds = true;
    int obstacleLink = -1, obstacleBox = -1, armI = -1, armJ = -1;
};

// The full measurement (used by `check` and for re-checking solutions).
static Clearance measure(const Scene &sc, const double *q)
{
    std::vector<V2> A, B;
    forward(sc, q, A, B);
    Clearance c;
    const size_t n = sc.links.size();
    for (size_t i = 0; i < n; ++i)
    {
        for (size_t k = 0; k < sc.boxes.size(); ++k)
        {
            double d = segmentBox(A[i], B[i], sc.boxes[k]) - sc.links[i].r;
            if (d < c.obstacle)
            {
                c.obstacle = d;
                c.obstacleLink = (int)i;
                c.obstacleBox = (int)k;
            }
        }
        if (sc.hasBounds)
            for (V2 p : {A[i], B[i]})
                if (p.x < sc.bmin[0] || p.y < sc.bmin[1] || p.x > sc.bmax[0] || p.y > sc.bmax[1])
                    c.inBounds = false;
        for (size_t j = i + 2; j < n; ++j)
        {
            double d = segmentSegment(A[i], B[i], A[j], B[j]) - sc.links[i].r - sc.links[j].r;
            if (d < c.arm)
            {
                c.arm = d;
                c.armI = (int)i;
                c.armJ = (int)j;
            }
        }
    }
    return c;
}

// The validity test (early exit): bfa's clearance test plus, optionally, arms apart.
static bool valid(const Scene &sc, const double *q)
{
    thread_local std::vector<V2> A, B;
    forward(sc, q, A, B);
    const size_t n = sc.links.size();
    for (size_t i = 0; i < n; ++i)
    {
        if (sc.hasBounds)
            for (V2 p : {A[i], B[i]})
                if (p.x < sc.bmin[0] || p.y < sc.bmin[1] || p.x > sc.bmax[0] || p.y > sc.bmax[1])
                    return false;
        const double inflated = sc.links[i].r + sc.margin;
        for (const Box &b : sc.boxes)
        {
            // The gap between the segment's bounding box and the box is a lower bound of their
            // distance: past the inflated radius on either axis, the exact test cannot fail.
            double gx = std::max(std::min(A[i].x, B[i].x) - (b.c.x + b.h.x), (b.c.x - b.h.x) - std::max(A[i].x, B[i].x));
            double gy = std::max(std::min(A[i].y, B[i].y) - (b.c.y + b.h.y), (b.c.y - b.h.y) - std::max(A[i].y, B[i].y));
            if (gx > inflated || gy > inflated)
                continue;
            if (segmentBox(A[i], B[i], b) <= inflated)
                return false;
        }
    }
    if (sc.selfCollision)
    {
        thread_local std::vector<V2> M;
        thread_local std::vector<double> H;
        M.resize(n);
        H.resize(n);
        for (size_t i = 0; i < n; ++i)
        {
            M[i] = 0.5 * (A[i] + B[i]);
            H[i] = 0.5 * norm(B[i] - A[i]);
        }
        for (size_t i = 0; i < n; ++i)
            for (size_t j = i + 2; j < n; ++j)
            {
                const double need = sc.links[i].r + sc.links[j].r + sc.armMargin;
                // Every point of a segment is within half its length of its midpoint: pairs whose
                // midpoints are farther apart than that plus the gap needed cannot fail.
                if (norm(M[i] - M[j]) >= H[i] + H[j] + need)
                    continue;
                if (segmentSegment2(A[i], B[i], A[j], B[j]) < need * need)
                    return false;
            }
    }
    return true;
}

// Bound on how far any capsule point moves when every joint turns monotonically by |dq_j|:
// |v| <= sum_j |dq_j/dt| * |p - joint_j| <= sum_j |dq_j/dt| * reach_j.
static double displacementBound(const Scene &sc, const double *dq)
{
    double s = 0.0;
    for (size_t j = 0; j < sc.links.size(); ++j)
        s += sc.reach[j] * std::fabs(dq[j]);
    return s;
}

// ---------------------------------------------------------------- OMPL side

static double wrapDiff(double a, double b)  // b - a, the shorter way round (SO2 interpolation)
{
    double d = std::fmod(b - a, 2.0 * M_PI);
    if (d > M_PI)
        d -= 2.0 * M_PI;
    else if (d < -M_PI)
        d += 2.0 * M_PI;
    return d;
}

// SO2^n with per-joint weights; the number of motion checks is ceil(bound / resolution), with
// the bound above, so no arm point moves more than `resolution` between two checks.
class ChainSpace : public ob::CompoundStateSpace
{
public:
    ChainSpace(const Scene &sc, bool reachWeights, double resolution) : sc_(sc), resolution_(resolution)
    {
        for (size_t i = 0; i < sc.links.size(); ++i)
        {
            auto so2 = std::make_shared<ob::SO2StateSpace>();
            so2->setName("j" + std::to_string(i + 1));
            addSubspace(so2, reachWeights ? sc.reach[i] : 1.0);
        }
        lock();
    }
    void angles(const ob::State *s, double *q) const
    {
        const auto *cs = s->as<ob::CompoundState>();
        for (size_t i = 0; i < sc_.links.size(); ++i)
            q[i] = cs->as<ob::SO2StateSpace::StateType>((unsigned)i)->value;
    }
    unsigned int validSegmentCount(const ob::State *s1, const ob::State *s2) const override
    {
        const size_t n = sc_.links.size();
        std::vector<double> a(n), b(n), d(n);
        angles(s1, a.data());
        angles(s2, b.data());
        for (size_t i = 0; i < n; ++i)
            d[i] = wrapDiff(a[i], b[i]);
        double bound = displacementBound(sc_, d.data());
        return std::max(1u, (unsigned)std::ceil(bound / resolution_));
    }

private:
    const Scene &sc_;
    double resolution_;
};

// Tip (x, y) of the chain: the position that says how far into the corridor the chain is.
class TipProjection : public ob::ProjectionEvaluator
{
public:
    TipProjection(const ChainSpace *space, const Scene &sc) : ob::ProjectionEvaluator(space), cs_(space), sc_(sc) {}
    unsigned int getDimension() const override { return 2; }
    void project(const ob::State *state, Eigen::Ref<Eigen::VectorXd> projection) const override
    {
        std::vector<double> q(sc_.links.size());
        cs_->angles(state, q.data());
        std::vector<V2> A, B;
        forward(sc_, q.data(), A, B);
        projection(0) = B.back().x;
        projection(1) = B.back().y;
    }

private:
    const ChainSpace *cs_;
    const Scene &sc_;
};

// A random linear projection of the joint angles (as OMPL's KinematicChainBenchmark demo).
class RandomProjection : public ob::ProjectionEvaluator
{
public:
    RandomProjection(const ChainSpace *space, unsigned dim) : ob::ProjectionEvaluator(space), cs_(space)
    {
        matrix_.computeRandom(space->getDimension(), dim);
    }
    unsigned int getDimension() const override { return (unsigned)matrix_.mat.rows(); }
    void project(const ob::State *state, Eigen::Ref<Eigen::VectorXd> projection) const override
    {
        std::vector<double> q(space_->getDimension());
        cs_->angles(state, q.data());
        matrix_.project(q.data(), projection);
    }

private:
    const ChainSpace *cs_;
    ob::ProjectionMatrix matrix_;
};

using PlannerFactory = std::function<ob::PlannerPtr(const ob::SpaceInformationPtr &)>;

static const std::map<std::string, PlannerFactory> &planners()
{
    static const std::map<std::string, PlannerFactory> m = {
        {"RRTConnect", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::RRTConnect>(si); }},
        {"RRT", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::RRT>(si); }},
        {"LazyRRT", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::LazyRRT>(si); }},
        {"TRRT", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::TRRT>(si); }},
        {"BiTRRT", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::BiTRRT>(si); }},
        {"KPIECE1", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::KPIECE1>(si); }},
        {"BKPIECE1", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::BKPIECE1>(si); }},
        {"LBKPIECE1", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::LBKPIECE1>(si); }},
        {"PRM", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::PRM>(si); }},
        {"LazyPRM", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::LazyPRM>(si); }},
        {"EST", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::EST>(si); }},
        {"BiEST", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::BiEST>(si); }},
        {"ProjEST", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::ProjEST>(si); }},
        {"SBL", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::SBL>(si); }},
        {"STRIDE", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::STRIDE>(si); }},
        {"PDST", [](const ob::SpaceInformationPtr &si) { return std::make_shared<og::PDST>(si); }},
    };
    return m;
}

// ---------------------------------------------------------------- output helpers

static std::string num(double v)
{
    if (!std::isfinite(v))
        return "null";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

static std::string quote(const std::string &s)
{
    std::string o = "\"";
    for (char c : s)
    {
        if (c == '"' || c == '\\')
            o += '\\';
        o += c;
    }
    return o + "\"";
}

static std::string clearanceJson(const Scene &sc, const Clearance &c)
{
    std::string s = "\"obstacle_gap\": " + num(c.obstacle) + ", \"arm_gap\": " + num(c.arm) +
                    ", \"in_bounds\": " + (c.inBounds ? "true" : "false");
    if (c.obstacleLink >= 0)
        s += ", \"closest_arm\": " + std::to_string(c.obstacleLink + 1) + ", \"closest_box\": " +
             quote(sc.boxes[c.obstacleBox].name);
    if (c.armI >= 0)
        s += ", \"closest_arm_pair\": [" + std::to_string(c.armI + 1) + ", " + std::to_string(c.armJ + 1) + "]";
    return s;
}

// Dense re-check of a motion q0 -> q1 (each joint by dq): the worst clearance at samples no
// more than `res` of arm-point motion apart.
static void motionMin(const Scene &sc, const std::vector<double> &q0, const std::vector<double> &dq, double res,
                      Clearance &worst, long &samples)
{
    const size_t n = q0.size();
    int steps = std::max(1, (int)std::ceil(displacementBound(sc, dq.data()) / res));
    std::vector<double> q(n);
    for (int k = 1; k <= steps; ++k)
    {
        double t = (double)k / steps;
        for (size_t i = 0; i < n; ++i)
            q[i] = q0[i] + t * dq[i];
        Clearance c = measure(sc, q.data());
        ++samples;
        if (c.obstacle < worst.obstacle)
        {
            worst.obstacle = c.obstacle;
            worst.obstacleLink = c.obstacleLink;
            worst.obstacleBox = c.obstacleBox;
        }
        if (c.arm < worst.arm)
        {
            worst.arm = c.arm;
            worst.armI = c.armI;
            worst.armJ = c.armJ;
        }
        worst.inBounds = worst.inBounds && c.inBounds;
    }
}

// ---------------------------------------------------------------- commands

struct Args
{
    std::vector<std::string> pos;
    std::map<std::string, std::string> opt;
    bool has(const std::string &k) const { return opt.count(k) != 0; }
    std::string get(const std::string &k, const std::string &d) const
    {
        auto it = opt.find(k);
        return it == opt.end() ? d : it->second;
    }
};

static Args parse(int argc, char **argv)
{
    Args a;
    for (int i = 1; i < argc; ++i)
    {
        std::string s = argv[i];
        if (s.rfind("--", 0) == 0)
        {
            std::string k = s.substr(2);
            if (k == "motion")
                a.opt[k] = "1";
            else if (i + 1 < argc)
                a.opt[k] = argv[++i];
            else
                throw std::runtime_error("flag " + s + " needs a value");
        }
        else
            a.pos.push_back(s);
    }
    return a;
}

static double defaultResolution(const Scene &sc)
{
    double thinnest = std::numeric_limits<double>::infinity();
    for (const Link &l : sc.links)
        thinnest = std::min(thinnest, l.r);
    return (thinnest + sc.margin) / 4.0;
}

static int cmdPlan(const Args &a)
{
    if (a.pos.size() < 2)
        throw std::runtime_error("usage: fig6_ompl plan SCENE --planner NAME --seed N --time SECONDS");
    Scene sc = readScene(a.pos[1]);
    const std::string plannerName = a.get("planner", "RRTConnect");
    const unsigned long seed = std::stoul(a.get("seed", "1"));
    const double timeLimit = std::stod(a.get("time", "30"));
    const std::string metric = a.get("metric", "reach");
    const std::string projection = a.get("projection", "tip");
    const double resolution = a.has("resolution") ? std::stod(a.get("resolution", "")) : defaultResolution(sc);
    auto pit = planners().find(plannerName);
    if (pit == planners().end())
        throw std::runtime_error("unknown planner " + plannerName);
    if (metric != "reach" && metric != "uniform")
        throw std::runtime_error("--metric is reach or uniform");

    ompl::msg::setLogLevel(ompl::msg::LOG_ERROR);
    ompl::RNG::setSeed((std::uint_fast32_t)seed);  // before any sampler or planner exists

    auto t0 = std::chrono::steady_clock::now();
    auto space = std::make_shared<ChainSpace>(sc, metric == "reach", resolution);
    if (projection == "tip")
        space->registerDefaultProjection(std::make_shared<TipProjection>(space.get(), sc));
    else if (projection == "random")
        space->registerDefaultProjection(std::make_shared<RandomProjection>(
            space.get(), (unsigned)std::max(2.0, std::ceil(std::log((double)sc.links.size())))));
    else
        throw std::runtime_error("--projection is tip or random");
    og::SimpleSetup ss(space);
    std::atomic<long> checks{0};
    const ChainSpace *cs = space.get();
    const size_t n = sc.links.size();
    ss.setStateValidityChecker([&sc, cs, n, &checks](const ob::State *s) {
        thread_local std::vector<double> q;
        q.resize(n);
        cs->angles(s, q.data());
        ++checks;
        return valid(sc, q.data());
    });
    auto si = ss.getSpaceInformation();
    si->setMotionValidator(std::make_shared<ob::DiscreteMotionValidator>(si));
    // Keep OMPL's own notion consistent with the override (used by a few planners' defaults).
    space->setLongestValidSegmentFraction(std::min(1.0, resolution / space->getMaximumExtent()));
    ob::ScopedState<> start(space), goal(space);
    for (size_t i = 0; i < n; ++i)
    {
        start[i] = sc.start[i];
        goal[i] = sc.goal[i];
    }
    space->enforceBounds(start.get());
    space->enforceBounds(goal.get());
    ss.setStartAndGoalStates(start, goal);
    ss.setPlanner(pit->second(si));
    ss.setup();
    auto t1 = std::chrono::steady_clock::now();
    ob::PlannerStatus status = ss.solve(timeLimit);
    auto t2 = std::chrono::steady_clock::now();
    const double setupTime = std::chrono::duration<double>(t1 - t0).count();
    const double solveTime = std::chrono::duration<double>(t2 - t1).count();
    const bool exact = status == ob::PlannerStatus::EXACT_SOLUTION;
    const long checksAtSolve = checks.load();

    std::string out = "{\"planner\": " + quote(plannerName) + ", \"seed\": " + std::to_string(seed) +
                      ", \"time_limit\": " + num(timeLimit) + ", \"status\": " + quote(status.asString()) +
                      ", \"solved\": " + (exact ? "true" : "false") + ", \"setup_seconds\": " + num(setupTime) +
                      ", \"solve_seconds\": " + num(solveTime) +
                      ", \"ompl_plan_seconds\": " + num(ss.getLastPlanComputationTime()) +
                      ", \"total_seconds\": " + num(setupTime + solveTime) +
                      ", \"validity_checks\": " + std::to_string(checksAtSolve) + ", \"resolution\": " + num(resolution) +
                      ", \"metric\": " + quote(metric) + ", \"projection\": " + quote(projection);
    if (exact)
    {
        auto t3 = std::chrono::steady_clock::now();
        og::PathGeometric &path = ss.getSolutionPath();
        // bfa's joint-space length: every joint's turn, summed in quadrature per segment.
        double length = 0.0;
        std::vector<double> q0(n), q1(n), dq(n);
        cs->angles(path.getState(0), q0.data());
        Clearance worst = measure(sc, q0.data());
        long samples = 1;
        for (size_t w = 0; w + 1 < path.getStateCount(); ++w)
        {
            cs->angles(path.getState(w), q0.data());
            cs->angles(path.getState(w + 1), q1.data());
            double s2 = 0.0;
            for (size_t i = 0; i < n; ++i)
            {
                dq[i] = wrapDiff(q0[i], q1[i]);
                s2 += dq[i] * dq[i];
            }
            length += std::sqrt(s2);
            motionMin(sc, q0, dq, resolution / 4.0, worst, samples);
        }
        out += ", \"waypoints\": " + std::to_string(path.getStateCount()) + ", \"length_rad\": " + num(length) +
               ", \"recheck\": {\"resolution\": " + num(resolution / 4.0) + ", \"samples\": " +
               std::to_string(samples) + ", " + clearanceJson(sc, worst) + ", \"seconds\": " +
               num(std::chrono::duration<double>(std::chrono::steady_clock::now() - t3).count()) + "}";
    }
    out += "}";
    std::printf("%s\n", out.c_str());
    return exact ? 0 : 1;
}

static int cmdCheck(const Args &a)
{
    if (a.pos.size() < 3)
        throw std::runtime_error("usage: fig6_ompl check SCENE STATES [--motion] [--resolution M]");
    Scene sc = readScene(a.pos[1]);
    const double resolution = a.has("resolution") ? std::stod(a.get("resolution", "")) : defaultResolution(sc);
    std::ifstream in(a.pos[2]);
    if (!in)
        throw std::runtime_error("cannot read states file " + a.pos[2]);
    std::vector<std::vector<double>> states;
    std::string line;
    while (std::getline(in, line))
    {
        auto hash = line.find('#');
        if (hash != std::string::npos)
            line.erase(hash);
        std::istringstream ss(line);
        std::vector<double> q;
        double x;
        while (ss >> x)
            q.push_back(x);
        if (q.empty())
            continue;
        if (q.size() != sc.links.size())
            throw std::runtime_error("a state needs one angle per link");
        states.push_back(q);
    }
    for (size_t k = 0; k < states.size(); ++k)
    {
        Clearance c = measure(sc, states[k].data());
        std::printf("{\"state\": %zu, \"valid\": %s, %s}\n", k, valid(sc, states[k].data()) ? "true" : "false",
                    clearanceJson(sc, c).c_str());
    }
    if (a.has("motion") && !states.empty())
    {
        Clearance worst = measure(sc, states[0].data());
        long samples = 1;
        const size_t n = sc.links.size();
        std::vector<double> dq(n);
        for (size_t k = 0; k + 1 < states.size(); ++k)
        {
            for (size_t i = 0; i < n; ++i)
                dq[i] = states[k + 1][i] - states[k][i];  // linear in the raw angles
            motionMin(sc, states[k], dq, resolution, worst, samples);
        }
        std::printf("{\"motion\": true, \"states\": %zu, \"samples\": %ld, \"resolution\": %s, %s}\n", states.size(),
                    samples, num(resolution).c_str(), clearanceJson(sc, worst).c_str());
    }
    return 0;
}

int main(int argc, char **argv)
{
    try
    {
        Args a = parse(argc, argv);
        if (a.pos.empty())
            throw std::runtime_error("usage: fig6_ompl plan|check|planners ...");
        if (a.pos[0] == "plan")
            return cmdPlan(a);
        if (a.pos[0] == "check")
            return cmdCheck(a);
        if (a.pos[0] == "planners")
        {
            for (const auto &p : planners())
                std::printf("%s\n", p.first.c_str());
            return 0;
        }
        throw std::runtime_error("unknown command " + a.pos[0]);
    }
    catch (const std::exception &e)
    {
        std::fprintf(stderr, "fig6_ompl: %s\n", e.what());
        return 2;
    }
}
