/* atomic.c - files that appear whole or not at all: written under a
 * temporary name beside the final one, renamed into place once complete.
 * The temporary name is NAME.tmp.PID; one that a killed run left behind
 * (SIGKILL, a crash: nothing could remove it) is removed by the next run
 * that writes NAME, once its process is known to be gone. */
#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core/mb-core.h"

/* the PID of "BASE.tmp.PID", or 0 when name is not one of base's */
static long
stale_pid(const char *name, const char *base)
{
	size_t n = strlen(base);
	if (strncmp(name, base, n) != 0 || strncmp(name + n, ".tmp.", 5) != 0)
		return 0;
	const char *digits = name + n + 5;
	long pid = 0;
	for (const char *c = digits; *c; c++)
		if (*c < '0' || *c > '9' || c - digits >= 9)
			return 0;
		else
			pid = 10 * pid + (*c - '0');
	return pid;
}

/* fn(dir/NAME, NAME, arg) for every entry NAME of dir but "." and ".."; none
 * when dir cannot be read */
static void
each_entry(const char *dir, void (*fn)(const char *path, const char *name, void *arg), void *arg)
{
	DIR *d = opendir(dir);
	struct dirent *e;
	while (d && (e = readdir(d))) {
		if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
			continue;
		char *p = mb_path_join(dir, e->d_name);
		fn(p, e->d_name, arg);
		free(p);
	}
	if (d)
		closedir(d);
}

static void
unlink_entry(const char *path, const char *name, void *arg)
{
	(void)name, (void)arg;
	unlink(path);
}

/* A dead run's temporary file or folder (mb-export's dir.tmp.PID, which
 * holds only the files it wrote): removed, the folder's files first. */
static void
remove_stale(const char *path)
{
	struct stat st;
	if (lstat(path, &st) != 0)
		return;
	if (S_ISDIR(st.st_mode)) {
		each_entry(path, unlink_entry, NULL);
		rmdir(path);
	} else {
		unlink(path);
	}
}

/* remove_stale(path) when name is base.tmp.PID of a process that no longer
 * exists (kill 0: ESRCH; a live one, or one of another user, stays) */
static void
remove_if_stale(const char *path, const char *name, void *base)
{
	long pid = stale_pid(name, base);
	if (pid && pid != (long)getpid() && kill((pid_t)pid, 0) != 0 && errno == ESRCH)
		remove_stale(path);
}

/* every NAME.tmp.PID of a dead process beside path (NAME its base name) */
static void
sweep_stale(const char *path)
{
	const char *slash = strrchr(path, '/');
	const char *base = slash ? slash + 1 : path;
	char *dir = slash ? mb_strdup(path) : mb_strdup(".");
	if (slash)
		dir[slash - path > 0 ? slash - path : 1] = 0;
	each_entry(dir, remove_if_stale, (void *)base);
	free(dir);
}

char *
mb_tmpfile_name(const char *path)
{
	size_t n = strlen(path) + 32;
	char *tmp = mb_malloc(n);
	snprintf(tmp, n, "%s.tmp.%ld", path, (long)getpid());
	sweep_stale(path);
	mb_tmpfile_register(tmp);
	return tmp;
}

FILE *
mb_atomic_open(const char *path, char **tmp)
{
	*tmp = mb_tmpfile_name(path);
	return mb_fopen(*tmp, "w", path);
}

void
mb_tmpfile_commit(char *tmp, const char *path)
{
	if (rename(tmp, path))
		mb_die("%s: cannot rename into place:", path);
	mb_tmpfile_release(tmp);
	free(tmp);
}

void
mb_atomic_commit(FILE *fp, char *tmp, const char *path)
{
	if (fflush(fp) || ferror(fp) || fclose(fp))
		mb_die("%s: write error:", path);
	mb_tmpfile_commit(tmp, path);
}
