/*
 * mb-sim.h - the virtual devices of mb-synth (lib/sim, the archive libmbsim.a).
 *
 * mb-synth makes a virtual material (truth, representatives, lights, keys);
 * its devices are modes named by its first argument, each implemented in its
 * own lib/synth-MODE.c and listed in bin/mb-synth.c's table of modes:
 *
 *	mb-synth probe ...    what the condenser probe's camera sees (sec. 4.1)
 *	mb-synth photos ...   the key photographs of phase 2 (sec. 4.2)
 *
 * A mode's function takes the arguments after the mode word (argv[0] is the
 * mode word itself, so getopt works as usual) and returns the exit status.
 */
#ifndef MB_SYNTH_H
#define MB_SYNTH_H

typedef int mb_synth_mode_fn(int argc, char **argv);

struct mb_synth_mode {
	const char *name;
	mb_synth_mode_fn *fn;
	const char *what;
};

/* lib/sim/synth-photos.c: the key photographs of phase 2 (man/mb-synth.1, PHOTOS) */
mb_synth_mode_fn mb_synth_photos;
/* lib/sim/synth-probe.c: the condenser probe's frames at truth texels (man/mb-synth.1, PROBE) */
mb_synth_mode_fn mb_synth_probe;

#endif
