function mpc = wscc9
%WSCC9  WSCC 3-machine, 9-bus system, MATPOWER case format v2.
%   Network, loads and generator schedule as published by P. M. Anderson and
%   A. A. Fouad, "Power System Control and Stability" (IEEE Press, 2nd ed. 2003),
%   Fig. 2.18 and 2.19 (the base-case load flow), also used by P. W. Sauer and
%   M. A. Pai, "Power System Dynamics and Stability" (Prentice Hall 1998),
%   Example 7.1 (Fig. 7.4). Bus numbering as in those books: generator terminal
%   buses 1, 2, 3 behind step-up transformers 1-4, 2-7, 3-9; loads A, B, C at
%   buses 5, 6, 8. Impedances in pu on 100 MVA; b is the total line charging.
%   Written for excite by hand from the published tables (not a MATPOWER copy:
%   MATPOWER's case9 numbers the buses differently and has other line data).
%   Vm/Va below are the published load-flow solution (starting values only;
%   excite solves the power flow itself with bus 1 as the swing bus).

mpc.version = '2';
mpc.baseMVA = 100;

%% bus data
%	bus_i	type	Pd	Qd	Gs	Bs	area	Vm	Va	baseKV	zone	Vmax	Vmin
mpc.bus = [
	1	3	0	0	0	0	1	1.040	0.0	16.5	1	1.1	0.9;
	2	2	0	0	0	0	1	1.025	9.3	18.0	1	1.1	0.9;
	3	2	0	0	0	0	1	1.025	4.7	13.8	1	1.1	0.9;
	4	1	0	0	0	0	1	1.026	-2.2	230	1	1.1	0.9;
	5	1	125	50	0	0	1	0.996	-4.0	230	1	1.1	0.9;
	6	1	90	30	0	0	1	1.013	-3.7	230	1	1.1	0.9;
	7	1	0	0	0	0	1	1.026	3.7	230	1	1.1	0.9;
	8	1	100	35	0	0	1	1.016	0.7	230	1	1.1	0.9;
	9	1	0	0	0	0	1	1.032	2.0	230	1	1.1	0.9;
];

%% generator data
%	bus	Pg	Qg	Qmax	Qmin	Vg	mBase	status	Pmax	Pmin
mpc.gen = [
	1	71.6	27.0	300	-300	1.040	247.5	1	250	10;
	2	163	6.7	300	-300	1.025	192	1	300	10;
	3	85	-10.9	300	-300	1.025	128	1	270	10;
];

%% branch data
%	fbus	tbus	r	x	b	rateA	rateB	rateC	ratio	angle	status	angmin	angmax
mpc.branch = [
	1	4	0	0.0576	0	250	250	250	1	0	1	-360	360;
	2	7	0	0.0625	0	250	250	250	1	0	1	-360	360;
	3	9	0	0.0586	0	300	300	300	1	0	1	-360	360;
	4	5	0.010	0.085	0.176	250	250	250	0	0	1	-360	360;
	4	6	0.017	0.092	0.158	250	250	250	0	0	1	-360	360;
	5	7	0.032	0.161	0.306	250	250	250	0	0	1	-360	360;
	6	9	0.039	0.170	0.358	150	150	150	0	0	1	-360	360;
	7	8	0.0085	0.072	0.149	250	250	250	0	0	1	-360	360;
	8	9	0.0119	0.1008	0.209	150	150	150	0	0	1	-360	360;
];
