# Exactness of the text form: every test vector through text and back must
# give the same records; prints how many elements differ (0 expected).
vec=$TOP/formats/vectors
diff=0
for v in "$vec"/valid-*.mbs; do
	mb-cat -t "$v" | sed '1,/^$/d' >a
	mb-cat -t "$v" | mb-cat -T | mb-cat -t | sed '1,/^$/d' >b
	diff=$((diff + $(cmp -l a b 2>/dev/null | wc -l)))
done
echo "text_roundtrip_bytes_differing $diff"
