// The ring R <= r <= R_m as a structured polar grid of quadrilaterals (orthogonal: the two-point flux is
// consistent and the 2-D solver is second order on it, as the radial one).  The .geo twin of
// cavitypde.porous.meshes.ring_mesh_file.  N (a multiple of 4) cells around, n_r = ceil(ln(R_m/R) N/(2 pi))
// across, uniform in ln r.  Physical groups: "cavity", "outer" (curves), "ring" (surface).
//   gmsh -2 -setnumber R 0.01 -setnumber Rm 0.05 -setnumber N 64 ring.geo
DefineConstant[ R = 0.01, Rm = 0.05, N = 64 ];
nr = Ceil(Log(Rm / R) * N / (2 * Pi));
q = (Rm / R)^(1 / nr);
Point(1) = {0, 0, 0};
For i In {0:3}
  Point(10 + i) = {R * Cos(i * Pi / 2), R * Sin(i * Pi / 2), 0};
  Point(20 + i) = {Rm * Cos(i * Pi / 2), Rm * Sin(i * Pi / 2), 0};
EndFor
For i In {0:3}
  Circle(10 + i) = {10 + i, 1, 10 + (i + 1) % 4};
  Circle(20 + i) = {20 + i, 1, 20 + (i + 1) % 4};
  Line(30 + i) = {10 + i, 20 + i};
EndFor
For i In {0:3}
  Curve Loop(i + 1) = {10 + i, 30 + (i + 1) % 4, -(20 + i), -(30 + i)};
  Plane Surface(i + 1) = {i + 1};
  Transfinite Curve{10 + i, 20 + i} = N / 4 + 1;
  Transfinite Curve{30 + i} = nr + 1 Using Progression q;
  Transfinite Surface{i + 1};
  Recombine Surface{i + 1};
EndFor
Physical Curve("cavity") = {10, 11, 12, 13};
Physical Curve("outer") = {20, 21, 22, 23};
Physical Surface("ring") = {1, 2, 3, 4};
Mesh.MshFileVersion = 2.2;
