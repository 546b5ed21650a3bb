# man/options.awk - the option summary of a tool's --help, from its man page.
#
#   awk -f man/options.awk man/mb-NAME.1 > obj/help/mb-NAME.c
#
# Writes C: mb_help_options, pairs of a mode and its summary, NULL-ended
# (lib/core/mb-core.h, mb_init).  Each item ".It Fl x Ar arg" of a tag list
# at the top level of a section becomes one line, the item's tag and the
# first sentence of its text.  Section OPTIONS gives the tool's own options
# (mode ""); any other section gives those of the mode named by the
# section's name in lower case, so that "mb-synth photos --help" lists the
# items of PHOTOS.  Only the mdoc a page's OPTIONS use is understood:
# in-line macros become their text, escapes plain ASCII.

BEGIN {
	nmodes = 0
	nm = ""
}

function esc(s) {
	gsub(/\\&/, "", s)
	gsub(/\\-/, "-", s)
	gsub(/\\e/, "\\", s)
	gsub(/\\\(mu/, "x", s)
	gsub(/\\\(en/, "-", s)
	gsub(/\\\(em/, "--", s)
	gsub(/\\\(mi/, "-", s)
	gsub(/\\\(sc/, "sec. ", s)
	gsub(/\\\(de/, " deg", s)
	gsub(/\\\(pc/, ".", s)
	gsub(/\\\(<=/, "<=", s)
	gsub(/\\\(>=/, ">=", s)
	gsub(/\\\(dq/, "\"", s)
	gsub(/\\\(aq/, "'", s)
	gsub(/\\\(\*p/, "pi", s)
	gsub(/\\\(\*r/, "rho", s)
	gsub(/\\\(\*S/, "Sigma", s)
	return s
}

# the words of a macro line, a "quoted phrase" being one word
function split_words(line, w,    n, q) {
	n = 0
	while (line != "") {
		sub(/^[ \t]+/, "", line)
		if (line == "")
			break
		if (substr(line, 1, 1) == "\"") {
			q = index(substr(line, 2), "\"")
			if (q == 0)
				q = length(line)
			w[++n] = substr(line, 2, q - 1)
			line = substr(line, q + 2)
		} else {
			match(line, /^[^ \t]+/)
			w[++n] = substr(line, 1, RLENGTH)
			line = substr(line, RLENGTH + 1)
		}
	}
	return n
}

function closing(t) { return t ~ /^[.,;:?!)\]]$/ }
function opening(t) { return t ~ /^[(\[]$/ }

# the text of one macro line (without its leading dot)
function render(line,    w, n, i, t, out, nospace, m, encl, tail) {
	n = split_words(line, w)
	out = ""
	nospace = 1
	encl = ""
	for (i = 1; i <= n; i++) {
		t = w[i]
		if (t == "Ns") { nospace = 1; continue }
		if (t ~ /^(Ar|Cm|Li|Pa|Va|Vt|Ev|Em|Sy|No|Sx|Ic|Dv|Er|Ms|Tn|It)$/)
			continue
		if (t == "Fl") {
			m = "-"
			if (i < n && !closing(w[i + 1]) && w[i + 1] != "|" && w[i + 1] !~ /^[A-Z][a-z]$/)
				m = "-" w[++i]
			t = m
		} else if (t == "Xr" && i + 2 <= n) {
			t = w[i + 1] "(" w[i + 2] ")"
			i += 2
		} else if (t == "Nm") {
			if (i < n && !closing(w[i + 1]) && w[i + 1] !~ /^[A-Z][a-z]$/)
				t = w[++i]
			else
				t = nm
		} else if (t == "Oo") {
			out = out (nospace ? "" : " ") "["
			nospace = 1
			continue
		} else if (t == "Oc") {
			out = out "]"
			nospace = 0
			continue
		} else if (t ~ /^(Op|Pq|Dq|Qq|Sq|Ql|Bq|Brq|Aq)$/) {
			m = t == "Op" || t == "Bq" ? "[" : t == "Pq" ? "(" : t == "Brq" ? "{" : t == "Aq" ? "<" : t == "Sq" || t == "Ql" ? "'" : "\""
			encl = (m == "[" ? "]" : m == "(" ? ")" : m == "{" ? "}" : m == "<" ? ">" : m) encl
			out = out (nospace ? "" : " ") m
			nospace = 1
			continue
		}
		# trailing punctuation closes an enclosure before it is written
		if (encl != "" && closing(t)) {
			tail = ""
			while (i <= n && closing(w[i]))
				tail = tail w[i++]
			if (i > n) {
				out = out encl tail
				encl = ""
				nospace = 0
				break
			}
			out = out tail
			i--
			nospace = 0
			continue
		}
		if (closing(t))
			out = out t
		else
			out = out (nospace ? "" : " ") t
		nospace = opening(t)
	}
	return esc(out encl)
}

function flush_item() {
	if (tag == "")
		return
	sentence = text
	# a sentence begins on a new line in mdoc; a second one on the same
	# line ends the first too
	if (match(sentence, /[.?!][)"']* [A-Z]/))
		sentence = substr(sentence, 1, RSTART + RLENGTH - 3)
	sub(/ +$/, "", sentence)
	line = sprintf("  %-14s  %s", tag, sentence)
	sub(/ +$/, "", line)
	summary[mode] = summary[mode] line "\n"
	tag = ""
}

# the text of an item's body line, until its first sentence has ended
function add_text(s) {
	if (done || s == "")
		return
	text = text (text == "" ? "" : " ") s
	if (s ~ /[.?!][)"']*$/)
		done = 1
}

/^\.\\"/ { next }

/^\.Sh / {
	flush_item()
	depth = 0
	section = substr($0, 5)
	gsub(/"/, "", section)
	mode = section == "OPTIONS" ? "" : tolower(section)
	next
}

/^\.Nm [^ ]/ && nm == "" { nm = $2 }

/^\.Bl / {
	flush_item()
	depth++
	if (depth == 1)
		taglist = $0 ~ /-tag/
	next
}

/^\.El/ {
	if (depth == 1)
		flush_item()
	depth--
	next
}

depth == 1 && taglist && /^\.It / {
	flush_item()
	if ($2 != "Fl")
		next
	tag = render(substr($0, 2))
	sub(/^It /, "", tag)
	text = ""
	done = 0
	if (!(mode in summary)) {
		modes[++nmodes] = mode
		summary[mode] = ""
	}
	next
}

depth == 1 && tag != "" && /^\.(Pp|Bd|Bl|Ed)/ { done = 1; next }

depth == 1 && tag != "" && /^\./ { add_text(render(substr($0, 2))); next }

depth == 1 && tag != "" { add_text(esc($0)); next }

END {
	flush_item()
	printf "/* generated from %s by man/options.awk: edit the page, not this */\n", FILENAME
	printf "#include \"core/mb-core.h\"\n\n"
	printf "const char *const mb_help_options[] = {\n"
	for (i = 1; i <= nmodes; i++) {
		s = summary[modes[i]]
		gsub(/\\/, "\\\\", s)
		gsub(/"/, "\\\"", s)
		gsub(/\n/, "\\n\"\n\t\t\"", s)
		sub(/\n\t\t"$/, "", s)
		printf "\t\"%s\",\n\t\t\"%s,\n", modes[i], s
	}
	printf "\tNULL,\n};\n"
}
