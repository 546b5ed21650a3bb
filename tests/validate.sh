#!/bin/sh
# tests/validate.sh - behind `make validate`: every tests/validate/*.sh, each
# printing accuracy figures as "name value" lines.
exec sh "$(dirname "$0")/scripts.sh" validate
