// Bed W x H with walls (left, right, bottom) and a free surface (top, y = 0), holding a circular cavity
// of radius a centred at (0, -depth).  The .geo twin of cavitypde.porous.meshes.bed_mesh_file (which is
// what the solver uses; it also accepts an outline R(theta) as a closed spline).  Lengths in m.
//   gmsh -2 -setnumber a 0.01 -setnumber depth 0.02 -setnumber N 64 bed_circle.geo
// Physical groups: "cavity", "surface", "walls" (curves), "bed" (surface).  Generated meshes are never
// committed: the solver builds them on demand into the user cache (CAVITYPDE_CACHE, XDG_CACHE_HOME/cavitypde
// or ~/.cache/cavitypde).
DefineConstant[ a = 0.01, depth = 0.02, W = 40 * depth, H = 20 * depth, N = 64, g = 0.5 ];
h0 = 2 * Pi * a / N;                       // mesh size on the cavity: N segments
Point(1) = {-W / 2, -H, 0};  Point(2) = {W / 2, -H, 0};
Point(3) = {W / 2, 0, 0};    Point(4) = {-W / 2, 0, 0};
Line(1) = {1, 2};  Line(2) = {2, 3};  Line(3) = {3, 4};  Line(4) = {4, 1};
Point(10) = {0, -depth, 0};
Point(11) = {a, -depth, 0};  Point(12) = {0, -depth + a, 0};
Point(13) = {-a, -depth, 0}; Point(14) = {0, -depth - a, 0};
Circle(11) = {11, 10, 12}; Circle(12) = {12, 10, 13}; Circle(13) = {13, 10, 14}; Circle(14) = {14, 10, 11};
Curve Loop(1) = {1, 2, 3, 4};
Curve Loop(2) = {11, 12, 13, 14};
Plane Surface(1) = {1, 2};
Physical Curve("cavity") = {11, 12, 13, 14};
Physical Curve("surface") = {3};
Physical Curve("walls") = {1, 2, 4};
Physical Surface("bed") = {1};
// size h0 (1 + g d / a) at distance d from the cavity, capped at 40 h0
Field[1] = Distance;  Field[1].CurvesList = {11, 12, 13, 14};  Field[1].Sampling = 400;
Field[2] = MathEval;  Field[2].F = Sprintf("Min(%g * (1 + %g * F1 / %g), %g)", h0, g, a, 40 * h0);
Background Field = 2;
Mesh.MeshSizeExtendFromBoundary = 0;  Mesh.MeshSizeFromPoints = 0;  Mesh.MeshSizeFromCurvature = 0;
Mesh.Algorithm = 6;  Mesh.MshFileVersion = 2.2;
