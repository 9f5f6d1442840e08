function mpc = smib
%SMIB  One machine against a (nearly) infinite bus, MATPOWER case format v2.
%   Written for excite's CCT test: G1 at bus 1 sends 80 MW over a lossless line
%   (x = 0.4 pu, no charging) to bus 2, where G2 (H = 1e6 s, x'd = 0.01 pu) stands
%   for the infinite bus and is the swing bus. No loads, no resistance.

mpc.version = '2';
mpc.baseMVA = 100;

%% bus data
%	bus_i	type	Pd	Qd	Gs	Bs	area	Vm	Va	baseKV	zone	Vmax	Vmin
mpc.bus = [
	1	2	0	0	0	0	1	1.05	0	100	1	1.1	0.9;
	2	3	0	0	0	0	1	1.00	0	100	1	1.1	0.9;
];

%% generator data
%	bus	Pg	Qg	Qmax	Qmin	Vg	mBase	status	Pmax	Pmin
mpc.gen = [
	1	80	0	300	-300	1.05	100	1	300	0;
	2	-80	0	300	-300	1.00	100	1	300	-300;
];

%% branch data
%	fbus	tbus	r	x	b	rateA	rateB	rateC	ratio	angle	status	angmin	angmax
mpc.branch = [
	1	2	0	0.4	0	250	250	250	0	0	1	-360	360;
];
