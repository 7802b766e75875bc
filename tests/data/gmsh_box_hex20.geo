// Source of gmsh_box_hex20.msh (Gmsh 4.8, built-in kernel):
//   gmsh -3 gmsh_box_hex20.geo -o gmsh_box_hex20.msh
// A 1.5 x 0.5 x 1.0 box, 3 x 2 x 2 structured second-order incomplete
// hexahedra (Gmsh type 17), with physical groups for the importer test.
Point(1) = {0, 0, 0, 1};
Point(2) = {1.5, 0, 0, 1};
Line(1) = {1, 2};
Transfinite Curve{1} = 4;
base[] = Extrude{0, 0.5, 0}{ Curve{1}; Layers{2}; Recombine; };
vol[] = Extrude{0, 0, 1.0}{ Surface{base[1]}; Layers{2}; Recombine; };
Physical Volume("soil") = {vol[1]};
Physical Surface("top") = {vol[0]};
Physical Surface("bottom") = {base[1]};
Physical Curve("bottom_front_edge") = {1};
Physical Point("origin") = {1};
Mesh.ElementOrder = 2;
Mesh.SecondOrderIncomplete = 1;
Mesh.MshFileVersion = 4.1;
Mesh.Binary = 0;
